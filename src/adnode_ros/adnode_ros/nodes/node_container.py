"""node_container: several of the package's nodes in one process, spun by one executor (what
rclcpp's component container does for C++ nodes).

    python -m adnode_ros.nodes.node_container [--executor events|single] \
        NODE [--ros-args ARGS --] [NODE ...] ...

(``--executor`` may stand anywhere outside a ``--ros-args ... --`` block.)

Each NODE is an executable of :data:`adnode_ros.launching.COMPOSABLE`; the ``--ros-args`` block
after it (params files, ``-p``, remappings) is that node's alone (rclpy's ``cli_args`` with
``use_global_arguments=False``), so each node reads exactly the parameters it reads as its own
process. Its topics, QoS and messages are unchanged; what changes is the way between the nodes:
they share one DDS participant (Fast DDS delivers between its own endpoints without a
transport) and one thread (:data:`EXECUTORS`), so a frame's hops from the tracker to the planner
cost no process switch (docs/nodes.md, node_container). ``adnode graph`` and ``adnode bench
graph`` start the camera pipeline this way (``--separate``: one process per node). Exit codes
as a node's: 2 for a bad parameter or an unknown NODE, named.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable

from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node

from adnode_ros.launching import COMPOSABLE
from adnode_ros.node_support.orderly_stop import spin_until_signal
from adnode_ros.node_support.runtime import run_nodes

#: ``--executor``: how the container dispatches its nodes' callbacks, one thread either way.
#: ``events`` (default): rclpy's events executor (rclpy.experimental), which dispatches from C++
#: as events arrive instead of rebuilding a wait set of every node's entities per callback
#: (measured, benchmarks/README.md: the frame → path p99 of both bench profiles met only with
#: it); ``single``: rclpy's SingleThreadedExecutor, as each node's own process spins.
EXECUTORS = {"events": EventsExecutor, "single": SingleThreadedExecutor}


def parse_arguments(argv: list[str]) -> tuple[str, list[tuple[str, list[str]]]]:
    """``[--executor NAME] NODE [--ros-args ... --] ...`` as (the :data:`EXECUTORS` key,
    [(executable, its own arguments)]). ``--executor NAME`` (or ``--executor=NAME``) may stand
    anywhere outside a node's ``--ros-args ... --`` block; inside one it is that node's
    argument. ValueError naming an unknown or repeated node or ``--executor`` value, a
    ``--ros-args`` block before any node, or no node at all."""
    executor: str | None = None
    out: list[tuple[str, list[str]]] = []
    inside = False
    args = iter(argv)
    for arg in args:
        if inside:
            if arg == "--":
                inside = False
            else:
                out[-1][1].append(arg)
        elif arg == "--":   # the end of a block that was never opened: nothing to end
            continue
        elif arg == "--executor" or arg.startswith("--executor="):
            value = arg.split("=", 1)[1] if "=" in arg else next(args, "")
            if value not in EXECUTORS:
                raise ValueError(f"node_container: --executor takes one of "
                                 f"{', '.join(EXECUTORS)}, got {value!r}")
            if executor is not None:
                raise ValueError("node_container: --executor given twice")
            executor = value
        elif arg == "--ros-args":
            if not out:
                raise ValueError("node_container: --ros-args before any node; give "
                                 "NODE [--ros-args ... --] for each node")
            inside = True
            out[-1][1].append(arg)
        elif arg in COMPOSABLE:
            if any(name == arg for name, _ in out):
                raise ValueError(f"node_container: {arg} given twice (one of each node)")
            out.append((arg, []))
        else:
            raise ValueError(f"node_container: unknown node {arg!r}; composable: "
                             f"{', '.join(COMPOSABLE)}")
    if not out:
        raise ValueError(f"node_container: no node given; composable: {', '.join(COMPOSABLE)}")
    return executor or "events", out


def node_factory(executable: str, own_args: list[str]) -> Callable[[], Node]:
    """A factory of ``executable``'s node reading only ``own_args``."""
    module, cls = COMPOSABLE[executable]

    def make() -> Node:
        node_class = getattr(importlib.import_module(module), cls)
        return node_class(cli_args=own_args or None, use_global_arguments=False)

    return make



def main(args=None) -> int:
    """Entry point of the ``node_container`` executable."""
    argv = list(sys.argv[1:] if args is None else args)
    try:
        executor, composition = parse_arguments(argv)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return run_nodes([(node_factory(name, own), own) for name, own in composition],
                     args=[sys.argv[0] if args is None else "node_container"],
                     run=lambda nodes: spin_until_signal(
                         nodes, executor_class=EXECUTORS[executor]))


if __name__ == "__main__":
    sys.exit(main())
