"""The package's front: the public names, lazy loading, the version, the type marker."""

from __future__ import annotations

import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

import aeromanip


def test_dir_lists_every_public_name_and_each_resolves():
    public = [n for n in dir(aeromanip) if not n.startswith("_")]
    assert public == sorted(n for n in aeromanip.__all__ if not n.startswith("_"))
    assert set(aeromanip.__all__) == {"__version__", *aeromanip._EXPORTS}
    assert "__version__" in dir(aeromanip)
    for name in public:
        assert getattr(aeromanip, name).__name__ == name


def test_import_stays_light():
    # the lazy exports keep numba (and the compiled core) out of a bare import
    code = "import sys, aeromanip; dir(aeromanip); print('numba' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_unknown_name_is_an_attribute_error():
    try:
        aeromanip.no_such_thing  # noqa: B018
    except AttributeError as e:
        assert "no_such_thing" in str(e)
    else:
        raise AssertionError("expected AttributeError")


def test_version_is_the_installed_distributions():
    assert aeromanip.__version__ == version("aeromanip")


def test_package_ships_the_type_marker():
    assert (Path(aeromanip.__file__).parent / "py.typed").is_file()
