"""``auv-symbolic cache {info,clear}``: the compiled-code cache (:mod:`auv_symbolic.compiled`).

``info`` prints where the cache is, why there (``AUV_SYMBOLIC_CACHE_DIR``,
``XDG_CACHE_HOME`` or the default), the compiler and CasADi version new
entries are built with, and every entry (function, flags, size, whether its
checksum holds); ``--json`` prints the same as JSON. ``clear`` removes every
entry (the next process that needs one builds it again).
"""

from __future__ import annotations

import json


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "cache", help="show or clear the compiled-code cache",
        description="Show or clear the cache of compiled CasADi code (built once per machine; "
                    "AUV_SYMBOLIC_CACHE_DIR moves it, AUV_SYMBOLIC_CACHE=0 turns it off).")
    sub = parser.add_subparsers(dest="cache_command", metavar="ACTION")
    info = sub.add_parser("info", help="where the cache is and what it holds")
    info.add_argument("--json", action="store_true", help="print JSON")
    info.set_defaults(func=run_info)
    clear = sub.add_parser("clear", help="remove every compiled entry")
    clear.set_defaults(func=run_clear)
    parser.set_defaults(func=lambda args: parser.print_help() or 2)


def _size(n: int) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000.0
    return f"{n} B"  # pragma: no cover


def run_info(args) -> int:
    from ..compiled import cache_info

    info = cache_info()
    if args.json:
        print(json.dumps(info.to_dict(), indent=1))
        return 0
    if info.location is None:
        print(f"compiled-code cache: off ({info.source}); each process compiles into a temporary folder")
    else:
        print(f"compiled-code cache: {info.location} (from {info.source})")
    print(f"compiler: {info.compiler or 'none (or AUV_SYMBOLIC_JIT=0): CasADi virtual machine only'}; "
          f"CasADi {info.casadi}")
    print(f"entries: {len(info.entries)}, {_size(info.total_bytes)}")
    for e in info.entries:
        state = "ok" if e.valid else "DAMAGED (rebuilt on next use)"
        what = " ".join(e.flags) if e.kind == "library" else f"({e.kind})"
        print(f"  {e.key[:16]}  {e.name:<24s} {what:<36s} {_size(e.size):>9s}  {e.created}  {state}")
    return 0


def run_clear(args) -> int:
    from ..compiled import cache_dir, clear_cache

    removed = clear_cache()
    where = cache_dir()
    print(f"removed {removed} compiled entr{'y' if removed == 1 else 'ies'} from {where}" if where is not None
          else "compiled-code cache is off (AUV_SYMBOLIC_CACHE=0): nothing to clear")
    return 0
