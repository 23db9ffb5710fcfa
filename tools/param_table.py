"""The nodes' parameter tables, the topic tables and the default params files, generated from the code.

    . ros2_ws/env.sh && python tools/param_table.py            # print every generated block
    . ros2_ws/env.sh && python tools/param_table.py --write    # put them into the docs
    . ros2_ws/env.sh && python tools/param_table.py --check    # exit 1 if a doc is out of date

Sources, so that the tables say what the nodes declare: each node's ``PARAMETERS`` table
(:class:`grstab.pipeline.ParameterSpec` rows, which the node declares through
:func:`grstab.ros.params.declare`), shown with the descriptor built from each row
(:func:`grstab.ros.params.descriptor`): ``gr_monitor.monitor_node.PARAMETERS`` (its own and every
``grstab.pipeline.PARAMETERS`` entry), ``gr_sim.sim_node.PARAMETERS``,
``gr_monitor.recorder_node.PARAMETERS``, ``gr_monitor.player_node.PARAMETERS`` (the modules are
imported from the source tree; no ``rclpy.init``, no node, no DDS). The topic tables come from
``grstab.outputs.TOPICS``, the service table from ``grstab.outputs.SERVICES``.

The installed default params files (``gr_monitor/config/monitor.yaml``, ``gr_sim/config/sim.yaml``)
are generated whole (:data:`GENERATED_FILES`). A generated block sits in a document between ``<!-- NAME:begin -->`` and ``<!-- NAME:end -->``
lines (see :data:`BLOCKS`); ``tests/test_docs.py`` fails when one is out of date.
"""
from __future__ import annotations

import argparse
import importlib
import pathlib
import re
import sys
from dataclasses import dataclass

ROOT = pathlib.Path(__file__).resolve().parents[1]
for _path in (ROOT, ROOT / "gr_sim", ROOT / "gr_monitor"):  # the source tree, not an older install
    if str(_path) not in sys.path:
        sys.path.insert(0, str(_path))


@dataclass(frozen=True)
class Param:
    """One declared parameter, as the docs show it."""

    name: str
    type: str
    default: str
    valid: str
    live: bool
    description: str


# --- reading the declarations ----------------------------------------------------------------

def _declared(module_name: str) -> list[tuple]:
    """(name, default, descriptor) of every row of ``module_name.PARAMETERS``."""
    from grstab.ros.params import descriptor

    module = importlib.import_module(module_name)
    return [(spec.name, spec.default, descriptor(spec)) for spec in module.PARAMETERS]


# --- formatting ------------------------------------------------------------------------------

def _number(x) -> str:
    if isinstance(x, bool):
        return str(x).lower()
    if isinstance(x, int) or (isinstance(x, float) and x.is_integer() and abs(x) < 1e6):
        return str(int(x)) if isinstance(x, int) else f"{x:.1f}"
    text = f"{x:.6g}"
    return re.sub(r"e([+-])0*(\d+)", lambda m: f"e{'-' if m.group(1) == '-' else ''}{m.group(2)}", text)


def _bound(x) -> str:
    if isinstance(x, float) and x.is_integer() and abs(x) < 1e6:
        return str(int(x))
    return _number(x)


def _value(v) -> str:
    if v is None:
        return "unset"
    if isinstance(v, str):
        return f"`{v}`" if v else '`""`'
    if isinstance(v, (list, tuple)):
        return "`[" + ", ".join(repr(x) for x in v) + "]`"
    return _number(v)


def _type_name(default) -> str:
    if hasattr(default, "name") and hasattr(default, "value") and not isinstance(default, (int, float, str)):
        return {"STRING_ARRAY": "string[]", "DOUBLE_ARRAY": "double[]", "INTEGER_ARRAY": "int[]",
                "BOOL_ARRAY": "bool[]", "STRING": "string", "DOUBLE": "double", "INTEGER": "int",
                "BOOL": "bool"}[default.name]
    if isinstance(default, bool):
        return "bool"
    if isinstance(default, int):
        return "int"
    if isinstance(default, float):
        return "double"
    if isinstance(default, str):
        return "string"
    if isinstance(default, (list, tuple)):
        if all(isinstance(x, str) for x in default):
            return "string[]"
        return "double[]" if all(isinstance(x, float) for x in default) else "array"
    raise TypeError(f"unexpected default {default!r}")


def _from_descriptor(name, default, descriptor) -> Param:
    typed_only = not isinstance(default, (bool, int, float, str, list, tuple))  # a Parameter.Type
    if descriptor.additional_constraints.startswith("one of: "):  # choices: shorter in the table
        valid = " / ".join(f"`{c}`" if c != "''" else '`""`' for c in descriptor.additional_constraints[8:].split(", "))
    elif descriptor.floating_point_range:
        r = descriptor.floating_point_range[0]
        valid = f"[{_bound(r.from_value)}, {_bound(r.to_value)}]"
    elif descriptor.integer_range:
        r = descriptor.integer_range[0]
        valid = f"[{r.from_value}, {r.to_value}]"
    elif descriptor.additional_constraints:
        valid = descriptor.additional_constraints
    else:
        valid = "–"
    description = descriptor.description
    return Param(name=name, type=_type_name(default), default="unset" if typed_only else _value(default),
                 valid=valid, live=not descriptor.read_only, description=description)


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def markdown(params: list[Param]) -> str:
    rows = ["| name | type | default | valid values | live | meaning |", "|---|---|---|---|---|---|"]
    for p in params:
        rows.append(f"| `{p.name}` | {p.type} | {_cell(p.default)} | {_cell(p.valid)} | "
                    f"{'yes' if p.live else 'no'} | {_cell(p.description)} |")
    return "\n".join(rows)


# --- the nodes -------------------------------------------------------------------------------

def monitor_parameters() -> list[Param]:
    return [_from_descriptor(*args) for args in _declared("gr_monitor.monitor_node")]


def sim_parameters() -> list[Param]:
    return [_from_descriptor(*args) for args in _declared("gr_sim.sim_node")]


def recorder_parameters() -> list[Param]:
    return [_from_descriptor(*args) for args in _declared("gr_monitor.recorder_node")]


def player_parameters() -> list[Param]:
    return [_from_descriptor(*args) for args in _declared("gr_monitor.player_node")]


def topic_rows(keys, offered_by: str) -> str:
    """Topics with type and offered QoS, from ``grstab.outputs.TOPICS`` (names as the nodes use them:
    relative ones resolve in the node's namespace)."""
    from grstab import outputs

    rows = [f"| topic | type | QoS (offered by the {offered_by}) | what |", "|---|---|---|---|"]
    for key in keys:
        t = outputs.TOPICS[key]
        q = t.qos
        history = "keep_all" if q.history == "keep_all" else f"keep_last {q.depth}"
        rows.append(f"| `{t.name}` | `{t.type_name.replace('/msg/', '/')}` | {q.reliability}, {history}, {q.durability} | "
                    f"{_cell(t.description)} |")
    return "\n".join(rows)


def monitor_topics() -> str:
    """The monitor's topics."""
    from grstab import outputs

    return topic_rows(outputs.MONITOR_OUTPUTS, "monitor")


def sim_topics() -> str:
    """The simulator's topics."""
    from grstab import outputs

    return topic_rows(outputs.SIM_OUTPUTS, "simulator")


def monitor_services() -> str:
    """The monitor's services, from ``grstab.outputs.SERVICES`` (names as the node creates them:
    ``~/`` is under the node's fully qualified name)."""
    from grstab import outputs

    rows = ["| service | type | what |", "|---|---|---|"]
    for key in outputs.MONITOR_SERVICES:
        service = outputs.SERVICES[key]
        type_name = service.type_name.replace("/srv/", "/")
        rows.append(f"| `{service.name}` | `{type_name}` | {_cell(service.description)} |")
    return "\n".join(rows)


def defaults_file(module_name: str, node: str, doc: str, launch_argument: str) -> str:
    """An installed params file with every parameter of ``module_name.PARAMETERS`` at its default."""
    from rclpy.parameter import Parameter

    from grstab import yaml12

    module = importlib.import_module(module_name)
    values = {spec.name: list(spec.default) if isinstance(spec.default, tuple) else spec.default
              for spec in module.PARAMETERS if not isinstance(spec.default, Parameter.Type)}
    header = (f"# {node}: every parameter at its default ({doc} has the meaning of each).\n"
              "# Generated by tools/param_table.py --write from the node's parameter table; do not edit: copy it,\n"
              f"# edit the copy, then: ros2 launch gr_monitor grstab.launch.py {launch_argument}:=/path/to/copy.yaml\n"
              "# '/**' applies to the node in any namespace and under any name.\n")
    return header + yaml12.dump({"/**": {"ros__parameters": values}}, sort_keys=False, default_flow_style=False,
                                width=100)


GENERATED_FILES: dict[str, callable] = {
    "gr_monitor/config/monitor.yaml": lambda: defaults_file("gr_monitor.monitor_node", "gr_monitor_node",
                                                            "docs/gr_monitor.md#parameters", "params_file"),
    "gr_sim/config/sim.yaml": lambda: defaults_file("gr_sim.sim_node", "gr_sim_node", "docs/gr_sim.md#parameters",
                                                    "sim_params_file"),
}
"""Whole files generated from the code (relative to the repository) -> generator of the text."""

BLOCKS: dict[str, dict[str, callable]] = {
    "docs/gr_sim.md": {"params": lambda: markdown(sim_parameters()), "topics-sim": sim_topics},
    "docs/gr_monitor.md": {"params": lambda: markdown(monitor_parameters()),
                           "params-recorder": lambda: markdown(recorder_parameters()),
                           "params-player": lambda: markdown(player_parameters()),
                           "topics-monitor": monitor_topics, "services-monitor": monitor_services},
}
"""Document (relative to the repository) -> block name -> generator of the block's text."""


# --- documents -------------------------------------------------------------------------------

def replace_block(text: str, name: str, content: str) -> str:
    """``text`` with the lines between ``<!-- NAME:begin -->`` and ``<!-- NAME:end -->`` set to
    ``content``; ValueError if the markers are missing or not one pair."""
    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    if text.count(begin) != 1 or text.count(end) != 1 or text.index(begin) > text.index(end):
        raise ValueError(f"expected one {begin} ... {end} pair")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    return f"{head}{begin}\n{content}\n{end}{tail}"


def updated(path: str) -> tuple[str, str]:
    """(current text, text with every generated block of ``path`` regenerated)."""
    current = (ROOT / path).read_text()
    text = current
    for name, generate in BLOCKS[path].items():
        try:
            text = replace_block(text, name, generate())
        except ValueError as exc:
            raise ValueError(f"{path}: {exc}") from None
    return current, text


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--write", action="store_true", help="regenerate the blocks in the docs")
    mode.add_argument("--check", action="store_true", help="exit 1 if a doc's blocks are out of date")
    args = parser.parse_args(argv)
    stale = []
    for path, generate in GENERATED_FILES.items():
        if args.write or args.check:
            text = generate()
            if not (ROOT / path).exists() or (ROOT / path).read_text() != text:
                stale.append(path)
                if args.write:
                    (ROOT / path).write_text(text)
        else:
            print(f"<!-- {path} -->\n{generate()}")
    for path, blocks in BLOCKS.items():
        if args.write or args.check:
            current, text = updated(path)
            if text != current:
                stale.append(path)
                if args.write:
                    (ROOT / path).write_text(text)
        else:
            for name, generate in blocks.items():
                print(f"<!-- {path}: {name} -->\n{generate()}\n")
    if args.check and stale:
        print(f"out of date: {', '.join(stale)} (run python tools/param_table.py --write)", file=sys.stderr)
        return 1
    if args.write:
        print(f"updated: {', '.join(stale)}" if stale else "all up to date")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
