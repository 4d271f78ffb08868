"""The one main() of every node here, in Jazzy's idiom.

``rclpy.init()`` (it returns None on Jazzy: no context manager), build the node, spin;
KeyboardInterrupt and ExternalShutdownException end it cleanly with exit code 0;
domain errors (bad parameters) print one line and exit 2; finally ``destroy_node()`` and
``rclpy.try_shutdown()``. A publish that fails because Ctrl-C already shut the context
down mid-callback is part of a clean exit, not an error.
"""
from __future__ import annotations

import sys

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

from ..errors import RinggyroError


def spin_main(factory, prog: str, args=None) -> int:
    """Run the node built by ``factory()`` until shutdown; return the exit code."""
    try:
        rclpy.init(args=args)
    except _rclpy.RCLError as exc:
        print(f'{prog}: error: invalid ROS arguments: {str(exc).splitlines()[0]}', file=sys.stderr)
        return 2
    node = None
    code = 0
    try:
        node = factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (RinggyroError, ParameterException) as exc:
        print(f'{prog}: error: {exc}', file=sys.stderr)
        code = 2
    except _rclpy.RCLError:
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code
