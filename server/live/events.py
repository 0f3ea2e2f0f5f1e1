"""The live pose as it travels from the session to its subscribers (the WebSocket viewers, the
3D view, LSL): typed, in degrees, unrounded; docs/api.md's JSON is made at the WebSocket edge."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import numpy as np
from numpy.typing import NDArray

from estimator.solver.result import STATUS_NAMES

FloatArray = NDArray[np.float64]


class PoseStatus(StrEnum):
    """The estimator's frame status (estimator.solver.result.STATUS_NAMES, same values)."""

    CONVERGED = "converged"
    BOUNDED = "bounded"
    FAILED = "failed"
    MISFIT = "misfit"
    DISTURBED = "disturbed"


assert tuple(PoseStatus) == STATUS_NAMES, "PoseStatus must follow the estimator's statuses"


@dataclass(frozen=True, eq=False)
class PoseEvent:
    """One live pose: frame `seq` of the recording at `t` (s since its first frame, device
    clock), `angles_deg` (n_fingers, 4) for `fingers`, columns in the pose file's JOINTS
    order (θ_MCP, θ_PIP, θ_DIP, φ_MCP); `sd_deg` the same shape, each angle's standard
    uncertainty in degrees, or None when the estimator gave none."""

    seq: int
    t: float
    status: PoseStatus
    residual_ut: float
    fingers: tuple[str, ...]
    angles_deg: FloatArray
    sd_deg: FloatArray | None = None

    @property
    def failed(self) -> bool:
        return self.status == PoseStatus.FAILED

    def angles_of(self, finger: str) -> FloatArray | None:
        """(4,) degrees of `finger` (JOINTS order), or None for a failed frame or a finger it lacks."""
        if self.failed or finger not in self.fingers:
            return None
        row: FloatArray = self.angles_deg[self.fingers.index(finger)]
        return row


#: what the hub carries: a pose, or an event message (docs/api.md's `{"event": ...}`)
Message = PoseEvent | dict[str, Any]


def seq_of(message: Message) -> int | None:
    """The frame number of a pose (None for an event)."""
    if isinstance(message, PoseEvent):
        return message.seq
    seq = message.get("seq")
    return seq if "event" not in message and isinstance(seq, int) else None


def is_pose(message: Message) -> bool:
    return isinstance(message, PoseEvent) or "event" not in message
