"""``fesdiagram diagram [SCENARIO] [--out FILE.svg|.dot]``: draw the block diagram."""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "diagram",
        help="render a scenario's block diagram (Graphviz SVG, or .dot text)",
        description=(
            "Build the scenario's diagram and render Drake's GetGraphvizString: SVG when "
            "Graphviz 'dot' is installed, otherwise the .dot text."
        ),
    )
    parser.add_argument("scenario", nargs="?", help="scenario YAML file (default: built-in)")
    parser.add_argument("--out", type=Path, help="output .svg or .dot (default: <name>.svg)")
    parser.add_argument("--participant", help="participant name or YAML file")
    parser.add_argument("--max-depth", type=int, default=None,
                        help="how many levels of nested diagrams to expand (default: all)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fesdiagram.builders.diagram import make_diagram
    from fesdiagram.errors import UserInputError
    from fesdiagram.scenario.loading import load_scenario

    scenario = load_scenario(args.scenario, participant=args.participant)
    built = make_diagram(scenario)
    dot = built.diagram.GetGraphvizString(max_depth=args.max_depth)
    out = args.out if args.out is not None else Path(f"{scenario.name}.svg")
    if out.suffix not in (".svg", ".dot"):
        raise UserInputError(f"--out: got {str(out)!r}, must end in .svg or .dot")
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix == ".dot":
        out.write_text(dot)
        print(out)
        return 0
    dot_exe = shutil.which("dot")
    if dot_exe is None:
        fallback = out.with_suffix(".dot")
        fallback.write_text(dot)
        print(fallback)
        print("hint: Graphviz 'dot' is not installed; render with "
              f"'dot -Tsvg {fallback} -o {out}' (apt-get install graphviz)", file=sys.stderr)
        return 0
    subprocess.run([dot_exe, "-Tsvg", "-o", str(out)], input=dot, text=True, check=True)
    print(out)
    return 0
