"""Shared by the oracle scripts: run inside tools/oracles/.venv, creating it on first use."""
import os
import subprocess
import sys
import venv

HERE = os.path.dirname(os.path.abspath(__file__))
VENV = os.path.join(HERE, ".venv")


def ensure(requirements: str) -> None:
    """Re-executes the calling script inside the venv with `requirements` installed."""
    py = os.path.join(VENV, "bin", "python")
    if os.path.realpath(sys.prefix) != os.path.realpath(VENV):
        if not os.path.exists(py):
            venv.create(VENV, with_pip=True)
        subprocess.check_call([py, "-m", "pip", "install", "-q", "-r", os.path.join(HERE, requirements)])
        os.execv(py, [py] + sys.argv)
