"""pylsl, with liblsl's own log kept off the operator's terminal.

liblsl (1.16 and later) logs through loguru to stderr at INFO: every process that touches LSL
printed ``INFO| Loaded default config`` and a build line before its own output. :func:`pylsl`
imports the module and, once per process and before any other LSL call, gives liblsl its
configuration with a ``[log]`` section: ``level = -2`` (errors only), or, with the environment
variable ``FESDIAGRAM_LSL_LOG=FILE``, everything at INFO into FILE (liblsl then says once on
stderr where it logs). A configuration file of the lab's own (``$LSLAPICFG``, ``./lsl_api.cfg``,
``~/lsl_api/lsl_api.cfg``, ``/etc/lsl_api/lsl_api.cfg``, the first found, as liblsl searches
them; e.g. its multicast or known-peers settings) is kept: its content goes to liblsl with the
``[log]`` section added, and one that has a ``[log]`` section of its own is left as it is.
"""

from __future__ import annotations

import os
import threading
from pathlib import Path
from types import ModuleType

LOG_ENV = "FESDIAGRAM_LSL_LOG"
"""Environment variable: a file for liblsl's full log (default: errors only, on stderr)."""

_lock = threading.Lock()
_configured = False


def lab_config_file() -> Path | None:
    """The lab's own liblsl configuration file, where liblsl would find it (None: none)."""
    candidates = [os.environ.get("LSLAPICFG", ""), "lsl_api.cfg",
                  "~/lsl_api/lsl_api.cfg", "/etc/lsl_api/lsl_api.cfg"]
    for name in candidates:
        if name and Path(name).expanduser().is_file():
            return Path(name).expanduser()
    return None


def config_content(lab_config: str = "", log_file: str = "") -> str:
    """liblsl's configuration: the lab's own (``lab_config``) plus a ``[log]`` section (errors
    only, or INFO into ``log_file``) unless the lab's has one."""
    if "[log]" in lab_config.lower():
        return lab_config
    log = f"[log]\nlevel = 0\nfile = {log_file}\n" if log_file else "[log]\nlevel = -2\n"
    return (lab_config.rstrip() + "\n\n" if lab_config.strip() else "") + log


def pylsl() -> ModuleType:
    """The ``pylsl`` module, liblsl configured (module docstring) on the first call."""
    global _configured
    import pylsl as module  # local: liblsl loads a shared library

    with _lock:
        if not _configured:
            lab = lab_config_file()
            text = lab.read_text(errors="replace") if lab is not None else ""
            setter = getattr(module, "set_config_content", None)
            if setter is not None:  # pylsl >= 1.16 (liblsl's own logging came with it)
                try:
                    setter(config_content(text, os.environ.get(LOG_ENV, "")))
                except (RuntimeError, OSError):
                    pass  # an older liblsl without the call: it logs as it always did
            _configured = True
    return module


def check_inlet_args(stream_name: str, resolve_timeout_s: float) -> None:
    """``ValueError`` naming the argument for an empty stream name or a resolve timeout that
    is not positive (what :func:`open_inlet` needs; the clients check it when built)."""
    if not stream_name:
        raise ValueError("stream_name: got an empty name")
    if not resolve_timeout_s > 0.0:
        raise ValueError(f"resolve_timeout_s: got {resolve_timeout_s}, must be > 0")


def open_inlet(stream_name: str, timeout_s: float) -> tuple[object, object]:
    """``(inlet, info)``: an inlet (1 s buffer, recovering after a network loss) on the LSL
    stream named ``stream_name``, and its full description; ``TimeoutError`` when no such
    stream is found within ``timeout_s`` (the marker and the IMU clients' one way in)."""
    module = pylsl()
    found = module.resolve_byprop("name", stream_name, 1, timeout_s)
    if not found:
        raise TimeoutError(f"LSL stream {stream_name!r} not found within {timeout_s} s")
    inlet = module.StreamInlet(found[0], max_buflen=1, recover=True)
    return inlet, inlet.info(timeout=timeout_s)
