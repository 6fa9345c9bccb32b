"""``auvjax controllers``: list the controllers a configuration can choose
(``[controller] type``), with their parameters and defaults.

``auvjax controllers --show NAME`` prints one of them as the ``[controller]`` section
it reads, every key at its default, and the other sections its parameters come from.
"""

from __future__ import annotations

from ..config.schema import describe_schema
from ..config.registry import (controller_names, controller_spec, describe_controller,
                                    describe_controllers)

__all__ = ["register", "run"]


def run(args) -> int:
    if not args.show:
        print(describe_controllers())
        return 0
    spec = controller_spec(args.show)  # ConfigError -> one line, exit 2
    text = describe_controller(args.show)
    if spec.reads:
        text += "\n\nthe sections it also reads, with defaults:\n" + describe_schema(spec.reads)
    print(text)
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "controllers", help="list the controllers with their parameters and defaults",
        description="List the controllers shipped with auvjax; choose one with "
        "`--set controller.type=NAME` (or `[controller] type = \"NAME\"` in a TOML file) "
        "and set its parameters with `--set controller.KEY=VALUE`.",
    )
    p.add_argument("--show", metavar="NAME",
                   help="print the [controller] section of NAME with every key at its "
                   f"default (one of {', '.join(controller_names())})")
    p.set_defaults(func=run)
