"""Model families behind one interface.

A family turns a model YAML into a nominal parameter set, reads recordings into `Dataset`s,
and predicts the measured outputs for a nominal parameter set plus any mechanisms from the
library (`rths_nodes.diagnosis.mechanisms`).  Everything else (locating, naming, fitting,
reporting) is family-agnostic.  A new family is one new module that subclasses `ModelFamily`
and registers itself in `FAMILIES`.
"""
from __future__ import annotations

import importlib
import os
from dataclasses import dataclass, field

import numpy as np
import yaml

from rths_nodes.diagnosis.mechanisms import ParameterSpec


@dataclass
class Dataset:
    """One recording as the diagnosis sees it.

    measured: the outputs the model is compared with, by name (primary first), each [its unit];
    inputs: whatever the family needs to predict them.  dt [s].  preceded_by: for a slice
    that starts inside its recording, (the whole recording, the slice's first sample in it).
    """

    name: str
    t: np.ndarray
    dt: float
    measured: dict[str, np.ndarray]
    inputs: dict[str, np.ndarray]
    info: dict = field(default_factory=dict)
    preceded_by: tuple['Dataset', int] | None = None

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def slice(self, start: int, stop: int, suffix: str = '') -> 'Dataset':
        """Samples start … stop−1 as a new dataset.  Inputs at S substeps per sample
        (info['substeps_recorded'], (n − 1)·S + 1 entries: a rig recording) keep the substeps
        from sample start to sample stop − 1."""
        n, every = len(self), self.info.get('substeps_recorded')

        def cut(v):
            if not isinstance(v, np.ndarray):
                return v
            if v.shape[:1] == self.t.shape:
                return v[start:stop].copy()
            if every and v.shape[0] == (n - 1) * every + 1:
                return v[start * every:(stop - 1) * every + 1].copy()
            return v
        whole, offset = self.preceded_by or (self, 0)
        return Dataset(self.name + suffix, self.t[start:stop].copy(), self.dt,
                       {k: v[start:stop].copy() for k, v in self.measured.items()},
                       {k: cut(v) for k, v in self.inputs.items()}, dict(self.info),
                       (whole, offset + start) if offset + start > 0 else None)


@dataclass
class Prediction:
    """Model outputs (same names as Dataset.measured) and the regressors used to bin the
    residual by operating regime (velocity, force, position, acceleration … [their units])."""

    outputs: dict[str, np.ndarray]
    regressors: dict[str, np.ndarray]
    contributions: dict[str, np.ndarray] = field(default_factory=dict)


class ModelFamily:
    """Interface of a model family.  Subclasses set `name`, `primary`, `units`, `supported`."""

    name = 'abstract'
    primary = ''                      # primary output name (the RMSE that is reported)
    units: dict[str, str] = {}        # unit of every output
    supported: tuple[str, ...] = ()   # mechanisms of the library the family can represent

    def __init__(self, nominal: dict[str, float], mechanisms: dict[str, dict] | None = None,
                 calibrate: list[str] | None = None, settings: dict | None = None,
                 source: str = ''):
        self.nominal = dict(nominal)
        self.mechanisms = {k: dict(v) for k, v in (mechanisms or {}).items()}
        self.calibrate = list(calibrate or [])
        self.settings = dict(settings or {})
        self.source = source
        for name in self.calibrate:
            if name not in self.nominal:
                raise ValueError(f'{source}: calibrate names {name!r}, not a nominal parameter '
                                 f'({", ".join(self.nominal)})')

    # --- to implement ---------------------------------------------------------------------
    @classmethod
    def from_document(cls, doc: dict, source: str) -> 'ModelFamily':
        raise NotImplementedError

    def to_document(self, nominal: dict[str, float], mechanisms: dict[str, dict]) -> dict:
        raise NotImplementedError

    def load(self, path: str) -> Dataset:
        raise NotImplementedError

    def simulate(self, ds: Dataset, nominal: dict[str, float],
                 mechanisms: dict[str, dict]) -> Prediction:
        """The model's outputs over the dataset, started from the dataset's first samples."""
        raise NotImplementedError

    # --- given ----------------------------------------------------------------------------
    def predict(self, ds: Dataset, nominal: dict[str, float],
                mechanisms: dict[str, dict]) -> Prediction:
        """The model's outputs over `ds`.  A slice that starts inside its recording (the
        held-out end of a single file) is simulated from the recording's start and cut: the
        model's internal states (the drum's speed, a Maxwell arm's stretch, the bristles)
        enter it as the model carries them there.  Started afresh at the cut, a state the
        outputs do not show starts wrong, and its transient (≈ 3·τ_v for a Maxwell arm)
        would count as model error."""
        if ds.preceded_by is None:
            return self.simulate(ds, nominal, mechanisms)
        whole, start = ds.preceded_by
        stop = start + len(ds)
        run = whole if stop == len(whole) else whole.slice(0, stop)
        pred = self.simulate(run, nominal, mechanisms)
        return Prediction({k: v[start:] for k, v in pred.outputs.items()},
                          {k: v[start:] for k, v in pred.regressors.items()},
                          {k: v[start:] for k, v in pred.contributions.items()})

    def parameter_specs(self, mechanism: str, datasets: list[Dataset]) -> list[ParameterSpec]:
        """Parameters of `mechanism` with physical bounds (may depend on the nominal)."""
        raise NotImplementedError

    def initial_guesses(self, mechanism: str, datasets: list[Dataset]) -> list[dict]:
        """Starting points for fitting `mechanism` (several for non-smooth ones)."""
        raise NotImplementedError

    def calibration_specs(self) -> list[ParameterSpec]:
        """Bounds of the nominal parameters that are re-estimated with every fit."""
        return [ParameterSpec(n, '', 0.0, float('inf'), max(abs(self.nominal[n]), 1e-12))
                for n in self.calibrate]

    def nominal_terms(self) -> tuple[str, ...]:
        """Library mechanisms the nominal model already contains (e.g. coulomb_friction)."""
        return ()

    def screen_partners(self, mechanism: str) -> tuple[str, ...]:
        """Nominal parameters that a screening fit of `mechanism` re-estimates with it, the
        rest held: those it trades with directly (a stiffening term changes the stiffness
        at the operating point, which the calibration has already matched, so held there
        the term cannot show)."""
        return ()

    def regime_not_entered(self, mechanism: str, datasets: list[Dataset], nominal: dict,
                           mechanisms: dict) -> str | None:
        """For a mechanism that acts only in a regime of its own (a slack line, a clipped
        input): a sentence saying that the model with these parameters never enters that
        regime over `datasets` (what the term then adds is not its own physics), else None
        (entered, not known, or a mechanism that acts everywhere)."""
        return None

    def can_reveal(self, mechanism: str, datasets: list[Dataset]) -> tuple[bool, str]:
        """Whether the recordings can show `mechanism` at all, and why not."""
        return mechanism in self.supported, '' if mechanism in self.supported else \
            f'the {self.name} family does not represent {mechanism}'


FAMILIES = {
    'actuator': 'rths_nodes.diagnosis.families.actuator',
    'mechanical_1dof': 'rths_nodes.diagnosis.families.mechanical_1dof',
}


def family_class(name: str):
    """The ModelFamily subclass registered as `name`."""
    module = importlib.import_module(FAMILIES[name])
    return module.FAMILY


def load_model(path: str | os.PathLike) -> ModelFamily:
    """Read a model YAML; its top-level key names the family."""
    path = os.fspath(path)
    try:
        with open(path) as fh:
            doc = yaml.safe_load(fh)
    except OSError as exc:
        raise ValueError(f'{path}: cannot read the model: {exc.strerror}') from exc
    except yaml.YAMLError as exc:
        raise ValueError(f'{path}: not valid YAML: {exc}') from exc
    if not isinstance(doc, dict) or not doc:
        raise ValueError(f'{path}: a model YAML needs one top-level key naming the family '
                         f'({", ".join(FAMILIES)})')
    for key in doc:
        if key in FAMILIES:
            return family_class(key).from_document(doc, path)
    raise ValueError(f'{path}: top-level key(s) {", ".join(map(str, doc))} name no model family; '
                     f'known: {", ".join(FAMILIES)}')
