"""Make sure a headless browser is there for the page tests.

Debian's chromium is installed with apt-get when we run as root (CI, a fresh machine);
otherwise the page tests are skipped with a message naming the missing browser.
"""

import os
import shutil
import subprocess
import sys

CANDIDATES = ("chromium", "chromium-browser", "google-chrome")


def find():
    """Path of a Chromium executable, or None."""
    for name in CANDIDATES:
        path = shutil.which(name)
        if path:
            return path
    return None


def apt_install(package, why):
    """``apt-get install package`` when we may (root, apt-get); True if it ran."""
    if os.geteuid() != 0 or not shutil.which("apt-get"):
        return False
    print(f"installing Debian's {package} {why}", flush=True)
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    subprocess.run(["apt-get", "update", "-qq"], check=True, env=env)
    subprocess.run(["apt-get", "install", "-y", "-qq", package], check=True, env=env,
                   stdout=subprocess.DEVNULL)
    return True


def ensure():
    """Install Debian's chromium when it is missing and we may; return its path or None."""
    path = find()
    if path is None:
        apt_install("chromium", "for the page tests")
        path = find()
    return path


if __name__ == "__main__":
    found = ensure()
    if found:
        print(f"tools.browser: page tests will use {found}")
    else:
        print("tools.browser: NO CHROMIUM FOUND and cannot install it (not root or no apt-get): "
              "the page tests will be SKIPPED", file=sys.stderr)
