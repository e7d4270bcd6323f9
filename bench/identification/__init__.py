"""Identification of measured records, by stage: the numerics behind :func:`bench.identify`.

:mod:`.records`
    The user's records: reading a file (text, LabVIEW ``.lvm``, ``.npy``, ``.npz``, MATLAB
    ``.mat``; :func:`read_record`) and preparing a record (detrending, its scale).
:mod:`.realization`
    The state-space realization of a record: one decomposition of its Gram matrix
    (:func:`bench.kernels.channel_gram`) gives every order's poles (:class:`StateSpaceModel`).
:mod:`.shapes`
    Residues by least squares, mode shapes, MPC, MAC, each mode's energy.
:mod:`.stabilisation`
    The stabilisation diagram: poles classified order by order and clustered into modes.
:mod:`.reporting`
    Each physical mode of a diagram reported from its own cluster: its median pole by damping.
:mod:`.traps`
    Detectors of traps in a record (a quiet start, a feed-through sample, a harmonic, a time
    skew, a drift between the halves), as pure functions, and their warnings.
:mod:`.bootstrap`
    The parametric bootstrap, its intervals and the residual's noise model (the bound beside it
    is :func:`bench.crb.residue_crb`).
:mod:`.engine`
    One record end to end (:func:`identify_record`), the stages composed.
:mod:`.operational`
    Ambient records (their correlation functions: NExT-ERA/MSTD, SSI-cov, SSI-dat) and forced
    records (their Markov parameters by OKID or least squares) made the impulse-like sequence
    the engine identifies; the stochastic model's bootstrap and the bounds of both.

The public entry point is :func:`bench.identify` (:mod:`bench.api`); the command is
``mstd-bench identify``. Dependencies point one way: operational -> engine -> traps, bootstrap
-> reporting -> stabilisation -> shapes, realization -> :mod:`bench.kernels`, records.
"""

from .bootstrap import NOISE_MODELS, interval_summary, residual_noise
from .engine import (
    DEFAULT_COLUMNS_MIN,
    DEFAULT_COLUMNS_PER_ORDER,
    MAX_COLUMNS,
    RecordResult,
    Settings,
    default_columns,
    identify_record,
)
from .realization import JOINT_METHODS, StateSpaceModel
from .records import DataError, Record, read_record
from .shapes import mac, mode_energy, mpc
from .stabilisation import CLASSES, MIN_MAC, TOL_DAMPING, TOL_FREQUENCY, Stabilisation

__all__ = ["CLASSES", "DEFAULT_COLUMNS_MIN", "DEFAULT_COLUMNS_PER_ORDER", "JOINT_METHODS",
           "MAX_COLUMNS", "MIN_MAC", "NOISE_MODELS", "TOL_DAMPING", "TOL_FREQUENCY", "DataError",
           "Record", "RecordResult", "Settings", "Stabilisation", "StateSpaceModel",
           "default_columns", "identify_record", "interval_summary", "mac", "mode_energy", "mpc",
           "read_record", "residual_noise"]
