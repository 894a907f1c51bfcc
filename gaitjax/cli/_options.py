"""Command-line flags built from the settings' own fields, and the settings built back from them.

A settings field that the command line exposes carries its help text, flag, unit scale and
check in its metadata (``gaitjax._settings.option``); ``add_flags`` turns it into an argparse
argument whose default is the library's default, shown in the flag's unit, and
``settings_from`` turns the parsed value back into the library's unit.  Fields are named
``"group.field"``: the groups of ``Settings`` (``candidates``, ``search``, ``refine``) and the
synthetic walker's parameters (``walker``).

Where a command's default differs from the library's, ``COMMAND_DEFAULTS`` says so; it is the
only place such a default is written.
"""

from __future__ import annotations

import dataclasses

from .._data.walker import WalkerParams
from .._settings import CandidateSettings, RefineSettings, SearchSettings, Settings, choices
from ._common import float_where, int_at_least, nonneg_float, positive_float

GROUPS = {"candidates": CandidateSettings, "search": SearchSettings, "refine": RefineSettings,
          "walker": WalkerParams}

#: Flags of the commands that run ``interpret`` (in the order ``--help`` lists them).
INTERPRET = ("search.k", "search.solver", "search.dp", "search.prune", "search.window", "candidates.merge_below",
             "candidates.walking_rules", "candidates.traits", "candidates.first_pass_s", "candidates.trait_rounds",
             "candidates.strict", "search.stance_weight")
#: The revised A* and the transition rule (paper V-A).
PATHS = ("search.paths", "search.delta", "search.transitions", "search.fr_threshold")
#: The continuous refinement (on by default; ``--no-refine``).
REFINE = ("refine.enabled", "refine.pixel_sigma", "refine.noise_floor", "refine.strict", "refine.fit_lengths",
          "refine.girdles")
#: The neck's position (``evaluate`` adds a third choice, ``oracle``).
ROOT = ("candidates.root",)
#: The synthetic walker of ``demo``.
WALKER = ("walker.height", "walker.speed", "walker.cadence", "walker.turn_deg_s")

#: Where a command's defaults differ from the library's.  ``evaluate`` and ``reconstruct`` see
#: real walkers: the walking-rule penalties measured on real capture plus the knowledge in the
#: walker's own frame, centred on the walker's own traits (two passes), the stance foot's cost,
#: and the head pose's neck as it is (the fidelity sweep, docs/design.md "Accuracy", measured
#: these best; "Knowledge that generalises" for the traits).  ``paper`` runs the revised A* with
#: the paper's 8 paths and, as the paper, no refinement.
REAL_WALKER = {"candidates.walking_rules": "walker", "candidates.root": "pnp", "search.stance_weight": 1000.0,
               "candidates.traits": "walker"}
COMMAND_DEFAULTS: dict[str, dict] = {
    "demo": {},
    "evaluate": dict(REAL_WALKER, **{"refine.noise_floor": None}),   # None: 1 % with a --detector profile, else 0
    "reconstruct": dict(REAL_WALKER, **{"refine.noise_floor": 0.01}),
    "paper": {"search.paths": 8, "refine.enabled": False},
}

_TYPES = {"positive": positive_float, "nonneg": nonneg_float, "int>=0": int_at_least(0), "int>=1": int_at_least(1), "int>=3": int_at_least(3), "finite": float_where(lambda v: True, "a finite number")}


def _field(name: str) -> tuple[type, dataclasses.Field]:
    group, field = name.split(".")
    cls = GROUPS[group]
    return cls, next(f for f in dataclasses.fields(cls) if f.name == field)


def default(command: str, name: str):
    """The command's default of ``name`` in the library's unit."""
    if name in COMMAND_DEFAULTS[command]:
        return COMMAND_DEFAULTS[command][name]
    return _field(name)[1].default


def dest(name: str) -> str:
    """The argparse destination of a field's flag (``--merge-mm`` -> ``merge_mm``; a pair
    ``--fit-lengths/--hold-lengths`` -> ``fit_lengths``)."""
    return _field(name)[1].metadata["flag"].split("/")[0].lstrip("-").replace("-", "_")


def add_flags(parser, command: str, names, extra_choices: dict | None = None, help: dict | None = None) -> None:
    """Add the flags of the fields ``names`` with ``command``'s defaults; ``extra_choices`` adds
    values to a ``Literal`` field's choices, ``help`` replaces a help text (both by name)."""
    for name in names:
        cls, f = _field(name)
        meta = f.metadata
        value = default(command, name)
        kw = {"help": (help or {}).get(name, meta["help"])}
        if f.type in (bool, "bool") and "/" in meta["flag"]:          # a pair: --on/--off, either default
            on, off = meta["flag"].split("/")
            parser.add_argument(on, action="store_true", dest=dest(name), default=bool(value),
                                help=kw["help"] + (" (default)" if value else ""))
            parser.add_argument(off, action="store_false", dest=dest(name),
                                help=f"the opposite of {on}" + ("" if value else " (default)"))
            continue
        if f.type in (bool, "bool"):
            if value is not bool(meta["negate"]):
                raise ValueError(f"{name}: a switch's command-line default must be {bool(meta['negate'])}")
            parser.add_argument(meta["flag"], action="store_true", **kw)
            continue
        allowed = choices(cls, f.name)
        if allowed is not None:
            kw["choices"] = tuple(allowed) + tuple((extra_choices or {}).get(name, ()))
        elif meta["check"] is not None:
            kw["type"] = _TYPES[meta["check"]]
        if meta["metavar"] is not None:
            kw["metavar"] = meta["metavar"]
        scale = meta["scale"]
        parser.add_argument(meta["flag"], default=value * scale if scale and value is not None else value, **kw)


def values_from(args, names) -> dict[str, dict]:
    """``{group: {field: value}}`` of the parsed flags of ``names``, in the library's units."""
    out: dict[str, dict] = {}
    for name in names:
        group, field = name.split(".")
        meta = _field(name)[1].metadata
        value = getattr(args, dest(name))
        if meta["negate"]:
            value = not value
        elif meta["scale"] and value is not None:
            value = value / meta["scale"]
        out.setdefault(group, {})[field] = value
    return out


def settings_from(args, command: str, names, **fixed) -> Settings:
    """The ``Settings`` of a command: its flags ``names``, its ``COMMAND_DEFAULTS`` for the
    fields it has no flag for, the library's defaults for the rest.  ``fixed``: ``group`` ->
    ``{field: value}`` decided by the command itself (e.g. the refinement's pixel noise)."""
    values = values_from(args, names)
    for name, value in COMMAND_DEFAULTS[command].items():
        group, field = name.split(".")
        values.setdefault(group, {}).setdefault(field, value)
    for group, fields in fixed.items():
        values.setdefault(group, {}).update(fields)
    values.pop("walker", None)
    return Settings(**{group: GROUPS[group](**fields) for group, fields in values.items()})


def walker_from(args) -> WalkerParams:
    """The synthetic walker's parameters of ``demo``'s flags."""
    return WalkerParams(**values_from(args, WALKER)["walker"])
