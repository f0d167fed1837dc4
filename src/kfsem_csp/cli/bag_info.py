"""``kfsem bag-info``: what a ROS bag holds, and the ``kfsem import-bag`` it suggests."""

from __future__ import annotations

import argparse
import json

from .console import EXIT_OK, _reader_may_close, _say


def _bag_info(args: argparse.Namespace) -> int:
    from ..io.bag_info import bag_info
    from ..io.bag_layout import command_line_names
    from .import_bag import gripper_reading

    with command_line_names():  # errors name this command's flags
        info = bag_info(args.bag, gripper_topic=args.gripper_topic, clock=args.clock,
                        **gripper_reading(args))
    with _reader_may_close():
        if args.json:
            print(json.dumps(info.to_dict(), indent=1))
        else:
            _say(info.lines())
    return EXIT_OK
