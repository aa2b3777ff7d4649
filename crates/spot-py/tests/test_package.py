"""The package surface: stubs, docstrings, help()."""

from __future__ import annotations

import inspect
import pydoc
from pathlib import Path

import spot
import spot.fpga
from spot import _stubgen


def test_stub_matches_the_generated_one():
    stub = Path(spot.__file__).with_name("__init__.pyi")
    assert stub.is_file(), "spot/__init__.pyi is not in the wheel"
    assert stub.read_text() == _stubgen.generate(), "regenerate with: python -m spot._stubgen > python/spot/__init__.pyi"
    assert Path(spot.__file__).with_name("py.typed").is_file()
    assert Path(spot.__file__).with_name("_native.pyi").is_file()


def test_every_public_name_has_a_docstring():
    missing = []
    for mod in (spot, spot.fpga, spot.errors):
        for name in mod.__all__:
            obj = getattr(mod, name)
            if inspect.isclass(obj) or inspect.isfunction(obj) or inspect.ismodule(obj):
                if not (obj.__doc__ or "").strip():
                    missing.append(f"{mod.__name__}.{name}")
                if inspect.isclass(obj):
                    for attr, member in vars(obj).items():
                        if not attr.startswith("_") and (inspect.isfunction(member) or isinstance(member, (property, classmethod, staticmethod))):
                            f = member.__func__ if isinstance(member, (classmethod, staticmethod)) else member
                            if not (getattr(f, "__doc__", None) or "").strip():
                                missing.append(f"{mod.__name__}.{name}.{attr}")
    assert not missing, f"no docstring: {missing}"


def test_help_of_detect_is_useful():
    text = pydoc.render_doc(spot.detect, renderer=pydoc.plaintext)
    for word in ("uint8", "uint16", "trace", "copied", "SPOT_DTYPE", "UnknownParameterError", "list"):
        assert word in text, word
    text = pydoc.render_doc(spot.GaussParams, renderer=pydoc.plaintext)
    assert "max_iterations" in text and "detector.threshold.sigma" in text


def test_all_names_exist():
    for name in spot.__all__:
        assert hasattr(spot, name), name
    for name in spot.fpga.__all__:
        assert hasattr(spot.fpga, name), name
