"""famc-batch's encoder options: famc-encode's own, and a manifest row's overrides.

The options are copied from :func:`famc.encoder.cli.build_parser` rather than
declared again, so a batch accepts exactly what famc-encode accepts (names,
types, choices, help, the ``--target-kg`` / ``--target-rmse`` exclusion) and
maps them to a configuration with famc-encode's own code; an option added
to famc-encode appears here without an edit.
"""
from __future__ import annotations

import argparse
import copy
import inspect
import os
from dataclasses import dataclass, field

from famc.encoder.config import EncoderConfig
from famc.encoder.errors import OptionError

__all__ = ["NOT_COPIED", "EncoderOptions", "add_encoder_options", "frame_rate", "option_key"]

#: famc-encode options about one input, one output or what one run prints:
#: a batch has its own (INPUTS, --out, -q) or none (--md5: the CSV has the MD5;
#: -o REC.pc2 names one reconstruction, not one per animation of a library).
NOT_COPIED = frozenset({"help", "input", "cache", "sample", "bitstream", "output", "md5", "quiet"})
#: famc-encode's group titles as the batch's help shows them.
_TITLES = {"options": "encoder options (as famc-encode; a manifest column overrides them per file)"}
_TRUE, _FALSE = ("1", "true", "yes", "on"), ("0", "false", "no", "off", "")


def _copy_action(action: argparse.Action, container: argparse._ActionsContainer) -> argparse.Action:
    """Add ``action`` to ``container`` with exactly the arguments its class was built with."""
    # Every Action class keeps its constructor's arguments as attributes of the same
    # name, so the signature says what to pass back (store_true takes no type, ...).
    params = inspect.signature(type(action)).parameters
    kwargs = {n: getattr(action, n) for n in params if n != "option_strings" and hasattr(action, n)}
    return container.add_argument(*action.option_strings, action=type(action), **kwargs)


def option_key(name: str) -> str:
    """An option or manifest column name as a key: ``--segment-frames`` -> ``segment_frames``."""
    return name.strip().lower().lstrip("-").replace("-", "_")


@dataclass
class EncoderOptions:
    """The encoder options of a batch parser: by manifest key, and which exclude which."""
    actions: dict[str, argparse.Action] = field(default_factory=dict)
    exclusive: dict[str, list[str]] = field(default_factory=dict)   # dest -> dests it excludes

    @property
    def keys(self) -> frozenset[str]:
        """The manifest columns that name an encoder option."""
        return frozenset(self.actions)

    def namespace(self, args: argparse.Namespace, row: dict[str, str],
                  base: str = ".") -> argparse.Namespace:
        """``args`` with a manifest ``row``'s options (key -> text) applied on top.

        Empty cells keep the command line's value; a flag column is true or
        false (``1/true/yes/on``, ``0/false/no/off``), so a row can also turn
        a command-line flag off.  A relative ``config`` path is relative to
        ``base`` (the manifest's folder).
        """
        ns = copy.copy(args)
        for key, text in row.items():
            action, text = self.actions[key], text.strip()
            if not text:
                continue
            value = self._flag(key, text) if action.nargs == 0 else self._value(action, key, text)
            if key == "config":
                value = os.path.join(base, value)
            for other in self.exclusive.get(action.dest, ()):
                setattr(ns, other, None)            # a row's --target-rmse replaces a global --target-kg
            setattr(ns, action.dest, value)
        return ns

    @staticmethod
    def _flag(key: str, text: str) -> bool:
        if text.lower() in _TRUE:
            return True
        if text.lower() in _FALSE:
            return False
        raise OptionError(f"column {key}: expected true or false, got {text!r}")

    @staticmethod
    def _value(action: argparse.Action, key: str, text: str) -> object:
        # The conversion argparse itself would apply to "--key text".
        try:
            value = action.type(text) if callable(action.type) else text
        except (TypeError, ValueError):
            kind = getattr(action.type, "__name__", "value")
            raise OptionError(f"column {key}: expected {kind}, got {text!r}") from None
        if action.choices is not None and value not in action.choices:
            choices = ", ".join(str(c) for c in action.choices)
            raise OptionError(f"column {key}: {text!r} is not one of {choices}")
        return value

    @staticmethod
    def config(ns: argparse.Namespace) -> tuple[EncoderConfig, tuple[str, float] | None]:
        """famc-encode's configuration of ``ns`` and its rate-control target (kind, goal), if any."""
        # famc-encode's own mapping of options to a configuration (config file, flags).
        from famc.encoder.cli import _config
        target = (("kg", ns.target_kg) if ns.target_kg is not None else
                  ("rmse", ns.target_rmse) if ns.target_rmse is not None else None)
        return _config(ns), target


def frame_rate(ns: argparse.Namespace) -> float | None:
    """``--fps`` of ``ns`` (a command line's or a manifest row's), checked as famc-encode checks it."""
    if ns.fps is None:
        return None
    from famc.encoder.formats.timing import check_fps
    return check_fps(ns.fps, "--fps")


def add_encoder_options(parser: argparse.ArgumentParser) -> EncoderOptions:
    """Copy famc-encode's encoder options into ``parser`` (groups and exclusions kept)."""
    from famc.encoder.cli import build_parser
    source = build_parser()
    found = EncoderOptions()
    copies: dict[int, argparse.Action] = {}
    for group in source._action_groups:
        actions = [a for a in group._group_actions if a.dest not in NOT_COPIED]
        if not actions:
            continue
        target = parser.add_argument_group(_TITLES.get(group.title, group.title))
        exclusive: dict[int, argparse._MutuallyExclusiveGroup] = {}
        for action in actions:
            mutex = next((m for m in source._mutually_exclusive_groups if action in m._group_actions), None)
            if mutex is not None and id(mutex) not in exclusive:
                exclusive[id(mutex)] = target.add_mutually_exclusive_group(required=mutex.required)
            container = target if mutex is None else exclusive[id(mutex)]
            copies[id(action)] = _copy_action(action, container)
            # Only options that store a value configure an encode; --version and the
            # like act on the command line and are no manifest column.
            if isinstance(action, (argparse._StoreAction, argparse._StoreConstAction)):
                found.actions.update({option_key(s): copies[id(action)] for s in action.option_strings
                                      if s.startswith("--")})
    for mutex in source._mutually_exclusive_groups:
        dests = [a.dest for a in mutex._group_actions]
        for dest in dests:
            found.exclusive[dest] = [d for d in dests if d != dest]
    return found
