"""Build hook: a wheel records the source revision it was built from.

``metadata.json`` of every command names the revision of the toolbox that
produced it.  A checkout (or an editable install) asks git directly; an
installed wheel has no repository, so the revision is written into the built
package as ``supercav_ctrl/_build_info.py`` when the wheel is built from a
checkout.  Everything else is declared in ``pyproject.toml``.
"""

import subprocess
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent


def _git(*args):
    try:
        return subprocess.run(["git", "-C", str(HERE), *args], capture_output=True, text=True,
                              timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None


class BuildPyWithRevision(build_py):
    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):  # an editable install asks git itself
            return
        revision = _git("rev-parse", "HEAD")
        status = _git("status", "--porcelain", "--untracked-files=no")
        target = Path(self.build_lib) / "supercav_ctrl" / "_build_info.py"
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(
            '"""Written when this package was built (setup.py); absent in a checkout."""\n\n'
            f"REVISION = {revision!r}\n"
            f"DIRTY = {None if status is None or revision is None else status != ''!r}\n")


setup(cmdclass={"build_py": BuildPyWithRevision})
