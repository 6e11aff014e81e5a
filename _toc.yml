format: jb-book
root: book/index
parts:
  - caption: Preface
    chapters:
      - file: book/preface/how-to-read
      - file: book/preface/conventions
      - file: book/gallery
  - caption: I Frames and rotations
    chapters:
      - file: book/part1/index
        sections:
          - file: book/part1/points-vectors-frames
          - file: book/part1/rotations-about-an-axis
          - file: book/part1/rotations
          - file: book/part1/quaternions
  - caption: II Lie groups
    chapters:
      - file: book/part2/index
        sections:
          - file: book/part2/so3
          - file: book/part2/se3
          - file: book/part2/dual-quaternions
  - caption: III Uncertainty
    chapters:
      - file: book/part3/index
        sections:
          - file: book/part3/small-transformations
          - file: book/part3/kinematic-chains
          - file: book/part3/gaussian-lie-groups
          - file: book/part3/confidence-regions
          - file: book/part3/registration
      - file: book/exercises/index
        sections:
          - glob: book/exercises/ex*
  - caption: IV Calculus on Lie groups
    chapters:
      - file: book/part4/index
        sections:
          - file: book/part4/integration
          - file: book/part4/gauss-newton
          - file: book/part4/kalman-filtering
  - caption: Appendices
    chapters:
      - file: book/appendices/index
        sections:
          - file: book/appendices/verified-formulas
          - file: book/appendices/errata
          - file: book/appendices/api/index
            sections:
              - file: book/appendices/api/frames
              - file: book/appendices/api/so3
              - file: book/appendices/api/se3
              - file: book/appendices/api/quaternion
              - file: book/appendices/api/euler
              - file: book/appendices/api/dual
              - file: book/appendices/api/dualquat
              - file: book/appendices/api/screw
              - file: book/appendices/api/uncertainty
              - file: book/appendices/api/confidence
              - file: book/appendices/api/integrate
              - file: book/appendices/api/registration
              - file: book/appendices/api/posegraph
              - file: book/appendices/api/estimation
              - file: book/appendices/api/interop
          - file: book/appendices/bibliography
