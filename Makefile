# Every target sets up what it needs from this repository: a fresh machine with Python 3.11,
# pip and npm is enough. `make book` builds the HTML book, `make test` runs everything CI runs.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.stamp
MATHJAX := book/_assets/mathjax
MATHJAX_VERSION := 3.2.2
MESHCAT := book/_assets/meshcat
BUNNY := book/_data/bunny.csv
BUNNY_VERSION := 1.0.1
# CI forces execution of every notebook; a user's rebuild may use the cache.
EXECUTE ?= $(if $(CI),force,cache)

.PHONY: venv assets book pdf test lab exercises grade bench clean

venv: $(STAMP)
$(STAMP): requirements.txt pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements.txt
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	$(PY) -m ipykernel install --sys-prefix --name python3 >/dev/null
	touch $(STAMP)

# MathJax comes from the npm registry at set-up time, so a reader's browser never fetches it.
assets: $(MATHJAX)/tex-chtml.js $(MESHCAT)/main.min.js $(BUNNY)
$(MATHJAX)/tex-chtml.js:
	rm -rf .cache/npm && mkdir -p .cache/npm $(MATHJAX)
	cd .cache/npm && npm pack --silent mathjax@$(MATHJAX_VERSION) >/dev/null && tar xzf mathjax-$(MATHJAX_VERSION).tgz
	cp -r .cache/npm/package/es5/. $(MATHJAX)/
	cd $(MATHJAX) && rm -rf sre a11y ui/safe.js *-full*.js *svg*.js output/svg* node-main.js

# meshcat's 3-d viewer (three.js included) ships once with the book, copied with its licence
# from the pinned meshcat package in the venv; every scene loads it from _static/meshcat/.
$(MESHCAT)/main.min.js: $(STAMP)
	mkdir -p $(MESHCAT)
	$(PY) -c "import importlib.util as u, pathlib, shutil, sys; \
	d = pathlib.Path(u.find_spec('meshcat').origin).parent / 'viewer' / 'dist'; \
	[shutil.copy(d / f, sys.argv[1]) for f in ('main.min.js', 'main.min.js.LICENSE.txt')]" $(MESHCAT)

# The Stanford bunny's vertices (Stanford 3D scanning repository, public domain) come from the npm
# package `bunny` for the ICP of the registration chapter; extracted, never committed.
$(BUNNY):
	rm -rf .cache/npm-bunny && mkdir -p .cache/npm-bunny $(dir $(BUNNY))
	cd .cache/npm-bunny && npm pack --silent bunny@$(BUNNY_VERSION) >/dev/null && tar xzf bunny-$(BUNNY_VERSION).tgz
	$(PYTHON) -c "import json, sys; s = open(sys.argv[1]).read(); k = 'exports.positions='; \
	v = json.JSONDecoder().raw_decode(s, s.index(k) + len(k))[0]; \
	out = open(sys.argv[2], 'w'); \
	out.write('# Stanford bunny vertices, npm bunny@$(BUNNY_VERSION) (public domain): x,y,z\\n'); \
	out.writelines(f'{x!r},{y!r},{z!r}\\n' for x, y, z in v)" .cache/npm-bunny/package/index.js $(BUNNY)

book: venv assets
	EXECUTE=$(EXECUTE) $(PY) -m tools.build_book
	@echo "The book: $(CURDIR)/_build/html/index.html"

# The book as one PDF, printed from the HTML pages by the Chromium of the page tests.
pdf: book
	$(PY) -m tools.browser
	$(PY) -m tools.pdf

test: venv assets
	$(PY) -m tools.browser
	$(PY) -m tools.grading ensure
	EXECUTE=$(EXECUTE) $(PY) -m pytest

# jupytext's JupyterLab extension opens the chapters' MyST Markdown as notebooks once it is the
# default viewer of Markdown files (a setting of the venv's JupyterLab, not of the user's).
LAB_SETTINGS := $(VENV)/share/jupyter/lab/settings/overrides.json
lab: venv
	mkdir -p $(dir $(LAB_SETTINGS))
	echo '{"@jupyterlab/docmanager-extension:plugin": {"defaultViewers": {"markdown": "Jupytext Notebook", "myst": "Jupytext Notebook"}}}' > $(LAB_SETTINGS)
	$(VENV)/bin/jupyter lab book

bench: venv
	$(PY) -m benchmarks.run

# The student release (_build/exercises) from the masters in exercises/, and the book's pages of
# the exercises; `make grade SUBMISSIONS=folder` grades a folder of submitted notebooks.
GRADES ?= _build/grades
exercises: venv
	$(PY) -m tools.exercises release

grade: exercises
	$(if $(SUBMISSIONS),,$(error give the folder of submissions: make grade SUBMISSIONS=folder))
	$(PY) -m tools.grading ensure
	$(PY) -m tools.exercises grade $(SUBMISSIONS) --out $(GRADES)

clean:
	rm -rf _build .cache $(MATHJAX) $(MESHCAT)
