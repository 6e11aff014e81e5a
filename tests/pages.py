"""Open built pages in headless Chromium and report what a reader would see go wrong."""

from dataclasses import dataclass, field
from pathlib import Path

from tools import browser

# Console messages that are known and harmless, each with the reason.
HARMLESS = (
    # sphinx-thebe puts its config script on every page twice (STACK.md).
    "Identifier 'THEBE_JS_URL' has already been declared",
    # pydata-sphinx-theme logs this at "error" level on a first visit with no stored theme.
    "Got invalid theme mode",
)

ARGS = [
    "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader", "--disable-quic",
    "--no-first-run", "--disable-background-networking", "--disable-component-update",
    "--disable-sync", "--use-angle=swiftshader",
]

LOCAL_SCHEMES = ("file:", "data:", "blob:", "about:")

# What a page reports once MathJax has typeset it: formulas left as TeX, TeX errors, and TeX
# outside any formula in the text a reader sees (a paragraph that Markdown broke in the middle
# of a formula, e.g. at a line that begins with "+ ", which starts a list).
PROBE = """async (marks) => {
  if (window.MathJax && MathJax.startup && MathJax.startup.promise) {
    await MathJax.startup.promise;
  }
  const math = Array.from(document.querySelectorAll('.math'));
  const raw = math.filter(e => !e.querySelector('mjx-container')).map(e => e.textContent.slice(0, 80));
  const errors = Array.from(document.querySelectorAll('mjx-merror')).map(e => e.textContent.slice(0, 80));
  const walk = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT);
  const code = 'pre, code, script, style, textarea, .math, mjx-container';
  while (walk.nextNode()) {
    const text = walk.currentNode.textContent;
    if (marks.some(m => text.includes(m)) && !walk.currentNode.parentElement.closest(code)) {
      raw.push(text.trim().slice(0, 80));
    }
  }
  return {math: math.length, raw: raw, tex_errors: errors,
          scenes: document.querySelectorAll('iframe.lielib-scene').length};
}"""

#: Marks of TeX that only a formula that MathJax did not typeset leaves in a page's text.
RAW_TEX = ("\\frac", "\\begin{", "\\mathbf", "\\operatorname", "$$")

# Inside a scene's frame: does its canvas hold a live WebGL context?
WEBGL = """() => {
  const c = document.querySelector('canvas');
  if (!c) return 'no canvas';
  const gl = c.getContext('webgl2') || c.getContext('webgl');
  if (!gl) return 'no WebGL context';
  return gl.isContextLost() ? 'context lost' : 'ok';
}"""


@dataclass
class Report:
    page: str
    math: int = 0
    raw_tex: list = field(default_factory=list)
    tex_errors: list = field(default_factory=list)
    network: list = field(default_factory=list)
    js_errors: list = field(default_factory=list)
    scenes: list = field(default_factory=list)  # (frame url, verdict)

    def problems(self):
        out = []
        if self.raw_tex:
            out.append(f"math left as raw TeX: {self.raw_tex[:3]}")
        if self.tex_errors:
            out.append(f"TeX errors: {self.tex_errors[:3]}")
        if self.network:
            out.append(f"network requests: {self.network[:5]}")
        if self.js_errors:
            out.append(f"JavaScript errors: {self.js_errors[:5]}")
        out += [f"3D scene {url}: {verdict}" for url, verdict in self.scenes if verdict != "ok"]
        return out


def harmless(text):
    return any(h in text for h in HARMLESS)


class Browser:
    """One Chromium for many pages; use as a context manager."""

    def __enter__(self):
        from playwright.sync_api import sync_playwright

        exe = browser.find()
        if exe is None:
            raise RuntimeError("no chromium on PATH")
        self._pw = sync_playwright().start()
        self._browser = self._pw.chromium.launch(executable_path=exe, args=ARGS)
        return self

    def __exit__(self, *exc):
        self._browser.close()
        self._pw.stop()

    def open(self, path: Path, screenshot: Path | None = None, settle_ms=1500) -> Report:
        page = self._browser.new_page(viewport={"width": 1200, "height": 900})
        report = Report(page=str(path))
        page.on("request", lambda r: None if r.url.startswith(LOCAL_SCHEMES)
                else report.network.append(r.url))
        page.on("console", lambda m: report.js_errors.append(m.text)
                if m.type == "error" and not harmless(m.text) else None)
        page.on("pageerror", lambda e: None if harmless(str(e)) else report.js_errors.append(str(e)))
        page.goto(path.resolve().as_uri(), wait_until="load")
        page.wait_for_timeout(settle_ms)
        probe = page.evaluate(PROBE, list(RAW_TEX))
        report.math, report.raw_tex, report.tex_errors = probe["math"], probe["raw"], probe["tex_errors"]
        for frame in page.frames[1:]:
            if frame.frame_element().get_attribute("class") and "lielib-scene" in (
                    frame.frame_element().get_attribute("class")):
                report.scenes.append((frame.url, frame.evaluate(WEBGL)))
        if screenshot is not None:
            page.screenshot(path=str(screenshot), full_page=True)
        page.close()
        return report


# What a reader sees of the navigation and the download menu.
NAVIGATION = """() => {
  const nav = document.querySelector('nav.bd-docs-nav');
  const out = [];
  if (!nav) return out;
  for (const cap of nav.querySelectorAll('p.caption')) {
    const list = cap.nextElementSibling;
    const first = list && list.querySelector('li a');
    out.push([cap.textContent.trim(), first ? first.textContent.trim() : null]);
  }
  return out;
}"""
DOWNLOADS = """() => Array.from(document.querySelectorAll('.dropdown-download-buttons a'))
  .map(a => [a.textContent.trim(), a.href])"""


def evaluate(b: "Browser", path: Path, script: str, settle_ms=300):
    """Run ``script`` in the page at ``path`` once it has loaded; return its value."""
    page = b._browser.new_page()
    try:
        page.goto(path.resolve().as_uri(), wait_until="load")
        page.wait_for_timeout(settle_ms)
        return page.evaluate(script)
    finally:
        page.close()
