"""The estimator's result: states per frame with a status and the residual."""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numpy.typing import NDArray

from estimator import _core
from estimator.io.poses import Poses
from estimator.kinematics import full_angles

FloatArray = NDArray[np.float64]


class FrameStatus(IntEnum):
    CONVERGED = _core.STATUS_CONVERGED  # solved, inside the bounds
    BOUNDED = _core.STATUS_BOUNDED      # solved, at least one angle on its bound
    FAILED = _core.STATUS_FAILED        # no estimate (no usable reading, or the solve failed)
    MISFIT = 3  # solved, but its residual says the model does not fit it (estimator.misfit)
    DISTURBED = 4  # solved, during a magnetic disturbance the model cannot explain


#: FrameStatus by value, as stored estimates and their exports spell it
STATUS_NAMES = ("converged", "bounded", "failed", "misfit", "disturbed")
#: the statuses whose angles range of motion and the report leave out (kept, and flagged)
UNJUDGED = frozenset({FrameStatus.FAILED, FrameStatus.MISFIT, FrameStatus.DISTURBED})


@dataclass
class EstimateResult:
    """t (F,) s; states (F, K, 3) rad, NaN where failed; status (F,); residual_ut (F,) RMS
    residual per used reading (µT); reseeded (F,) frames solved from fresh starts; background:
    how the uniform background field was handled, and message: why (estimator.uniform);
    refined: what the rig refinement on this recording did, empty when it did not run;
    misfit (F,): frames whose residual says the model does not fit them (estimator.misfit),
    and misfit_culprit: 'offsets' or 'model' when they are many enough to warn, else '';
    rigs: how many rigs' estimates the states are the median of (estimator.consensus);
    sd_deg (F, K, 4): each angle's standard uncertainty in degrees, pose file order (θ_MCP,
    θ_PIP, θ_DIP, φ_MCP), calibration included; NaN where failed or not judged."""

    t: FloatArray
    fingers: list[str]
    states: FloatArray
    status: NDArray[np.int8]
    residual_ut: FloatArray
    reseeded: NDArray[np.bool_]
    background: str = ""
    message: str = ""
    refined: str = ""
    misfit: NDArray[np.bool_] | None = None
    misfit_culprit: str = ""
    rigs: int = 1
    sd_deg: FloatArray | None = None

    @property
    def n_frames(self) -> int:
        return int(self.t.shape[0])

    @property
    def estimated_fraction(self) -> float:
        return float(np.mean(self.status != FrameStatus.FAILED)) if self.n_frames else 0.0

    @property
    def rigs_note(self) -> str:
        """What the summaries say of a median over several rigs; '' for one rig."""
        return "" if self.rigs == 1 else (f"poses: the median of {self.rigs} rigs' estimates "
                                          "(the fit and its alternatives)")

    def poses(self) -> Poses:
        """Angles in degrees, in the pose file's order (θ_DIP = 2/3 θ_PIP)."""
        return Poses(self.t, list(self.fingers), np.degrees(full_angles(self.states)))
