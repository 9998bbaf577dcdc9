"""tools/uv_args.py: uv is given pip's package sources, so both resolve the same versions."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _module():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("uv_args", ROOT / "tools" / "uv_args.py")
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    sys.modules["uv_args"] = mod
    spec.loader.exec_module(mod)
    return mod


def test_pip_sources_become_uv_options_and_missing_local_paths_are_dropped(
    tmp_path: Path,
) -> None:
    mod = _module()
    index = tmp_path / "simple"
    index.mkdir()
    wheels = tmp_path / "wheels"
    wheels.mkdir()
    caps = tmp_path / "constraints.txt"
    caps.write_text("torch<=2.14.1\n")
    settings = [
        ("cert", "/etc/ssl/certs/ca-certificates.crt"),  # not a source: ignored
        ("find-links", str(wheels)),
        ("constraint", str(caps)),
        ("extra-index-url", f"file://{index} file://{tmp_path / 'absent'}"),
        ("find-links", str(wheels)),  # the same folder from another scope: once
        ("index-url", "https://pypi.org/simple"),
    ]
    assert mod.uv_args(settings) == [
        "--index-strategy", "unsafe-best-match",
        "--find-links", str(wheels),
        "--constraint", str(caps),
        "--extra-index-url", f"file://{index}",
        "--index-url", "https://pypi.org/simple",
    ]  # fmt: skip


def test_without_pip_settings_only_the_resolution_rule_is_given() -> None:
    assert _module().uv_args([]) == ["--index-strategy", "unsafe-best-match"]


def test_pip_config_list_lines_are_parsed_in_every_scope(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    mod = _module()

    class Done:
        stdout = (
            ":env:.find-links='/opt/wheels'\n"
            "global.extra-index-url='file:///a file:///b'\n"
            'user.index-url="https://example.org/simple"\n'
            "not a setting\n"
        )

    monkeypatch.setattr(mod.subprocess, "run", lambda *a, **k: Done())
    assert mod.pip_settings() == [
        ("find-links", "/opt/wheels"),
        ("extra-index-url", "file:///a file:///b"),
        ("index-url", "https://example.org/simple"),
    ]
