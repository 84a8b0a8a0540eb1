"""A checked study: its runs (the reference cars, then the designs), what each run is told, and
what fixes its results table."""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

from cosim.build import source_hash
from cosim.scenarios import SCENARIO_TYPES, Metric, Scenario
from cosim.settings import MasterSettings
from cosim.sweep.constraints import Constraint
from cosim.sweep.sampling import Parameter, designs
from cosim.system import SUSPENSIONS

# the reference cars a study runs first: run id -> suspension (the paper's H2 car, the
# conventional car), with every swept setting at its default
REFERENCES = {"his_baseline": "his", "conventional": "conventional"}


@dataclass(frozen=True)
class Run:
    """One design on every scenario: ``values`` are its swept settings by address."""

    id: str
    suspension: str
    values: dict = field(default_factory=dict)


def design_ids(count: int) -> list[str]:
    """The run ids of ``count`` designs: ``d0000``, ``d0001``, ... (wider past 10000)."""
    width = max(4, len(str(count - 1)))
    return [f"d{k:0{width}d}" for k in range(count)]


def ignored_sections(suspension: str) -> set[str]:
    """The configuration sections of the other suspensions: the car with ``suspension`` has
    none of them (:data:`cosim.system.SUSPENSIONS`)."""
    return {s.section for s in SUSPENSIONS.values() if s.name != suspension}


@dataclass(frozen=True)
class Study:
    """A checked study. ``fixed`` holds settings for every run (the ``preset``'s switches
    among them) and ``defaults`` the value each swept address has when a run does not set it
    (the reference cars); a design that breaks one of the ``constraints`` is infeasible."""

    name: str
    suspension: str
    scenarios: tuple[str, ...]
    parameters: tuple[Parameter, ...]
    sampler: str
    points: int
    seed: int
    metrics: tuple[str, ...]
    handling: str | None
    ride: str | None
    references: bool
    fixed: dict
    defaults: dict
    preset: str | None = None
    constraints: tuple[Constraint, ...] = ()

    def outputs(self) -> tuple[str, ...]:
        """What a run records after its swept settings: the metrics, then the other
        quantities the constraints limit."""
        return tuple(dict.fromkeys((*self.metrics, *(c.address for c in self.constraints))))

    def feasible(self, row: dict) -> bool:
        """Whether the table ``row`` keeps every constraint."""
        return all(c.violation(row[c.address]) == 0.0 for c in self.constraints)

    def designs(self) -> list[dict]:
        """The swept values of every design, in a fixed order (same seed, same designs)."""
        return designs(self.parameters, self.sampler, self.points, self.seed)

    def runs(self) -> list[Run]:
        """The reference cars first (baseline H2 design, conventional car), then the designs."""
        designs = self.designs()
        return self.references_runs() + [Run(i, self.suspension, v) for i, v in
                                         zip(design_ids(len(designs)), designs)]

    def references_runs(self) -> list[Run]:
        """The reference cars' runs (none without ``references``)."""
        return [Run(name, car) for name, car in REFERENCES.items()] if self.references else []

    def settings(self, run: Run) -> dict:
        """Everything a run is told: the fixed settings, then its own values."""
        return {**self.fixed, **run.values}

    def sections(self, run: Run) -> dict[str, dict]:
        """The run's settings by configuration section ("vehicle", "master",
        "scenario.<name>", ...)."""
        sections: dict[str, dict] = {}
        for address, value in self.settings(run).items():
            head, rest = address.split(".", 1)
            if head == "scenario":
                head, rest = address.rsplit(".", 1)
            sections.setdefault(head, {})[rest] = value
        return sections

    @staticmethod
    def master(name: str, sections: dict[str, dict]) -> MasterSettings:
        """The master settings of a run's ``sections`` on scenario ``name``: the run's
        ``[master]`` over the scenario's own defaults (a ValueError if they do not go
        together: :meth:`cosim.scenarios.ScenarioType.master_settings`)."""
        return SCENARIO_TYPES[name].master_settings(sections.get("master", {}))

    def scenario(self, name: str, sections: dict[str, dict]) -> Scenario:
        """Scenario ``name`` with the run's options on the run's vehicle, its step checked (a
        ValueError if the scenario cannot run with it:
        :meth:`cosim.scenarios.Scenario.check_step`)."""
        scenario = SCENARIO_TYPES[name].build(vehicle=sections.get("vehicle"),
                                              **sections.get(f"scenario.{name}", {}))
        scenario.check_master(self.master(name, sections))
        return scenario

    def shown(self, run: Run) -> dict:
        """The swept addresses' values in effect for ``run``; None where its car has none."""
        s, ignored = self.settings(run), ignored_sections(run.suspension)
        return {a: None if a.split(".")[0] in ignored else s.get(a, d)
                for a, d in self.defaults.items()}

    def spec(self, fmus: dict[str, Path]) -> dict:
        """What fixes the table's contents (checked on --resume), with the source hashes of the
        built ``fmus`` (FMU name -> file)."""
        return {"suspension": self.suspension, "scenarios": list(self.scenarios),
                "parameters": [asdict(p) for p in self.parameters], "sampler": self.sampler,
                "points": self.points, "seed": self.seed, "metrics": list(self.metrics),
                "references": self.references, "fixed": self.fixed,
                **({"constraints": [asdict(c) for c in self.constraints]}
                   if self.constraints else {}),
                "fmus": {n: source_hash(n) for n in sorted(fmus)}}

    def parameters_text(self, values: dict) -> str:
        """``address=value, ...`` of the swept settings in ``values`` (a row, a run's)."""
        def short(value) -> str:
            return f"{value:.4g}" if isinstance(value, (int, float)) else str(value)

        return ", ".join(f"{p.address}={short(values[p.address])}" for p in self.parameters)


def metric_of(address: str) -> Metric:
    """The :class:`cosim.scenarios.Metric` that ``address``, ``<scenario>.<metric>``, names
    (a checked address: the study file's are checked by :func:`cosim.sweep.load_study`)."""
    scenario, name = address.split(".", 1)
    return next(m for m in SCENARIO_TYPES[scenario].metrics if m.name == name)


def larger_is_better(address: str) -> bool:
    """Whether the metric ``address`` is maximised: peaks are minimised; a minimum (the RCF:
    rollover margin) and a metric of the whole run marked ``maximise`` are maximised."""
    metric = metric_of(address)
    return metric.kind == "min" or metric.maximise
