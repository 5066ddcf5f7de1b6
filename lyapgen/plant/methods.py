"""The table of design methods: plant kind, method keys and gain names (SPEC §2).

Pure data, read by the loader to refuse unknown keys before any design runs.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class MethodInfo:
    name: str
    kind: str                 # "state" (states/dynamics) or "mechanical" (coordinates)
    keys: tuple               # keys allowed directly under design:
    gains: tuple              # gain names allowed under design.gains
    implemented: bool = True


_COMMON = ("method", "gains", "cancellation")

METHODS = {m.name: m for m in (
    MethodInfo("backstepping", "state", _COMMON, ("c",)),
    MethodInfo("adaptive_backstepping", "state", _COMMON, ("c", "gamma")),
    MethodInfo("tuning_functions", "state", _COMMON, ("c", "gamma")),
    MethodInfo("mrac", "state", _COMMON + ("reference_model", "Q"), ("gamma",)),
    MethodInfo("lyapunov_redesign", "state", _COMMON + ("uncertainty", "nominal", "Q", "R"), ("gamma",)),
    MethodInfo("sontag", "state", _COMMON + ("clf", "Q", "R"), ()),
    MethodInfo("lqr", "state", _COMMON + ("Q", "R"), ()),
    MethodInfo("robot_pd", "mechanical", _COMMON + ("setpoint",), ("Kp", "Kd")),
    MethodInfo("robot_adaptive", "mechanical", _COMMON, ("Lambda", "K", "gamma")),
    MethodInfo("integral_adaptive", "state", _COMMON + ("inertia", "force", "weighting"), ("k", "gamma", "Lambda")),
)}
