"""``auvjax scenarios``: list the named scenarios, one line each.

``auvjax scenarios --show NAME`` prints the TOML file of one of them.
"""

from __future__ import annotations

from ..config.scenarios import list_scenarios, scenario_file

__all__ = ["register", "run"]


def run(args) -> int:
    if args.show:
        print(scenario_file(args.show).read_text(encoding="utf-8"), end="")
        return 0
    items = list_scenarios()
    width = max(len(n) for n, _ in items)
    for name, desc in items:
        print(f"{name:<{width}}  {desc}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "scenarios", help="list the named scenarios",
        description="List the scenarios shipped with auvjax; use one with "
        "`auvjax simulate --scenario NAME` (and `--set` to override any key).",
    )
    p.add_argument("--show", metavar="NAME", help="print the TOML file of scenario NAME")
    p.set_defaults(func=run)
