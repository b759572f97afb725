"""The suite and its trial list: which object, instruction, seed and settings each trial uses.

Two instruction sets (``instructions``):

- ``bank`` (benchmark v2, the default): every labelled part of every category, and the whole
  object, are asked; trial i of a category asks ask ``(i + i // n) mod A`` of its A asks on
  instance ``i mod n`` (so each ask meets different instances), in a phrasing drawn from the
  template bank by the trial's seed (bench/instructions.py: test-only templates and held-out
  words on the test split, development templates elsewhere). The categories come from
  ``suites``: ``seen`` (the training categories) and ``unseen`` (objects/splits.py's held-out
  ones, never trained or tuned on).
- ``fixed`` (benchmark v1, kept to read old runs): one phrase per category, INSTRUCTIONS below.

Two more suites (``suites``) ask the bank's instructions of other scenes:

- ``real``: the packaged real meshes (objects/packaged.py: pybullet's mug, robosuite's bottle,
  can, cereal box, milk carton, lemon, bread; every labelled part and the whole object) and any
  user mesh folder given with ``mesh_dir`` (bench/mesh_dir.py); trials_per_category per object.
- ``clutter``: 2-4 objects on the table (test instances of the seen categories): trial i of a
  category puts its instance with 1-3 others of other categories; every second group of three
  trials adds a second instance of the asked category, and the instruction then tells the two
  apart by a relation ("the leftmost mug", "the biggest bowl"). The judge fails a grasp on any
  other object than the one asked (bench/judging.py: ``wrong_object``), found by the ground truth
  with the scene rule the relation names (pipeline.evaluation.meant_index).

Every trial uses seed ``seed + i``. Table IV and Fig. 2 trials cycle over the categories and use
the same (object, ask, seed) at every level of their grid, so the levels are paired; so are the
``antipodal`` trials (the same trial with the classical antipodal generator instead of the
diffusion model) with the main trials.
"""

from __future__ import annotations

import difflib
from dataclasses import asdict, dataclass, field, replace

from ovgrasp_studio import configs
from ovgrasp_studio.configs import knob
from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.pipeline.params import SAMPLERS, PipelineParams
from ovgrasp_studio.session.manifest import check_seed

# benchmark v1's table: category -> (target part, instruction); every part is one the category's objects label.
INSTRUCTIONS: dict[str, tuple[str, str]] = {
    "bottle": ("neck", "grasp the bottle by its neck"),
    "bowl": ("rim", "grasp the bowl by its rim"),
    "box": ("lid", "grasp the box by its lid"),
    "hammer": ("handle", "grasp the hammer by its handle"),
    "knife": ("handle", "grasp the knife by its handle"),
    "mug": ("handle", "grasp the mug by its handle"),
    "pan": ("handle", "grasp the pan by its handle"),
    "scissors": ("handles", "grasp the scissors by the handles"),
    "spatula": ("handle", "grasp the spatula by its handle"),
    "tshape": ("stem", "grasp the T-shaped object by its stem"),
}
# suite -> the object split its instances come from
SUITES = {"test": "test", "val": "val", "train": "train"}
INSTRUCTION_SETS = ("bank", "fixed")
CATEGORY_SUITES = ("seen", "unseen")             # training categories / held-out (zero-shot) ones
SCENE_SUITES = ("real", "clutter")               # packaged and user meshes / multi-object scenes
SUITE_NAMES = CATEGORY_SUITES + SCENE_SUITES
STEPS_GRID = (5, 10, 25, 50, 100)                # Table IV
VISIBLE_RATIOS = (1.0, 0.8, 0.6, 0.4)            # Fig. 2a: fraction of the observed surface kept
DENSITIES = (1024, 512, 256, 128)                # Fig. 2b: points in the cloud
NOISE_LEVELS = (0.5, 1.0, 2.0, 4.0)              # Fig. 2c: times the sensor model's axial noise and jitter
KINDS = ("main", "antipodal", "steps", "visible", "density", "noise")
GRID_KINDS = KINDS[2:]       # Table IV and Fig. 2: only g* is reported, so only g* is simulated (bench/trial.py)


def _choose(kind: str, name: str, known) -> str:
    if name in known:
        return name
    close = difflib.get_close_matches(name, list(known), n=3)
    raise InvalidInputError(f"unknown {kind} {name!r}" + (f"; did you mean {', '.join(close)}?" if close else ""),
                            hint=f"{kind if kind != 'category' else 'categorie'}s: {', '.join(known)}")


# The pipeline fields a schema-1 record kept flat beside the suite's own.
_FLAT_PIPELINE = ("candidates", "steps", "sampler", "temperature", "n_views", "top_band_m", "waist", "record_rollouts")


def _nest_pipeline(data: dict) -> dict:
    """Schema 1 -> 2: the flat pipeline fields move into ``pipeline``; runs made before these
    existed sampled the exact reverse process and used SAM's masks only."""
    flat = {"temperature": 1.0, "top_band_m": 0.0, "waist": False, "record_rollouts": 1} | \
        {k: data.pop(k) for k in _FLAT_PIPELINE if k in data}
    return data | {"pipeline": flat}


def _fixed_instructions(data: dict) -> dict:
    """Schema 2 -> 3: runs before the template bank asked benchmark v1's one phrase per category."""
    return {"instructions": "fixed"} | data


def _category_suites_only(data: dict) -> dict:
    """Schema 3 -> 4: runs before the real and clutter suites asked the category suites alone."""
    return {"suites": list(CATEGORY_SUITES)} | data


@dataclass(frozen=True)
class BenchConfig:
    """Everything that decides which trials exist and how each is run."""

    SCHEMA_VERSION = 4              # run.json's "config_version"; older records migrate (configs.py)
    MIGRATIONS = {1: _nest_pipeline, 2: _fixed_instructions, 3: _category_suites_only}

    suite: str = knob("test", "object split the trials draw from: test (reported figures), val (choices) or train", choices=tuple(SUITES))
    instructions: str = knob("bank", "bank: every labelled part and the whole object, phrasings from the template "
                                     "bank (benchmark v2); fixed: benchmark v1's one phrase per category",
                             choices=INSTRUCTION_SETS)
    suites: tuple[str, ...] = knob(SUITE_NAMES, "suites (bank): seen (training categories), unseen (the held-out, "
                                                "zero-shot ones), real (packaged and --mesh-dir meshes), clutter "
                                                "(2-4 objects on the table)")
    mesh_dir: str = knob("", "real suite: also every object of this folder (one sub-folder per object: mesh.<ext>, "
                             "parts/<part>.<ext>, optional object.json; bench/mesh_dir.py)")
    categories: tuple[str, ...] = knob((), "categories, comma-separated (default: every category of --suites; "
                                           "fixed: benchmark v1's ten)")
    trials_per_category: int = knob(100, "Table II/III trials per category (the paper: 100); bank: cycling over "
                                         "the category's asks")
    antipodal: bool = knob(False, "also run every main trial with the classical antipodal generator on the "
                                  "observed cloud (the baseline with another generator; twice the trials)")
    seed: int = knob(0, "first trial seed: trial i of a category uses seed + i")
    # the pipeline of every trial; its seed is each trial's own (suite seed + trial index)
    pipeline: PipelineParams = PipelineParams(record_rollouts=1)   # g*'s rollout, so a failure replays
    # optional parts
    steps_trials: int = knob(0, "Table IV: trials per (T, sampler) cell (0: off)")
    steps_grid: tuple[int, ...] = knob(STEPS_GRID, "Table IV's T values")
    robustness_trials: int = knob(0, "Fig. 2: trials per visible ratio, per density and per noise level (0: off)")
    visible_ratios: tuple[float, ...] = knob(VISIBLE_RATIOS, "Fig. 2a: fractions of the observed surface kept")
    densities: tuple[int, ...] = knob(DENSITIES, "Fig. 2b: points in the cloud")
    noise_levels: tuple[float, ...] = knob(NOISE_LEVELS, "Fig. 2c: depth-noise scales (times the sensor model's "
                                                         "axial noise and lateral jitter; 1 = as documented)")

    def __post_init__(self):
        _choose("suite", self.suite, SUITES)
        _choose("instruction set", self.instructions, INSTRUCTION_SETS)
        if not self.suites:
            raise InvalidInputError("no suite chosen", hint=f"suites: {', '.join(SUITE_NAMES)}")
        for s in self.suites:
            _choose("suite", s, SUITE_NAMES)
        if self.mesh_dir and "real" not in self.suites:
            raise InvalidInputError("--mesh-dir adds objects to the real suite, which is not chosen",
                                    hint="add real to --suites")
        if (self.steps_trials or self.robustness_trials) and not self.chosen_categories:
            raise InvalidInputError("Table IV and Fig. 2 trials cycle over the seen and unseen categories, and "
                                    "none is chosen", hint="add seen (or unseen) to --suites, or set "
                                                           "--steps-trials 0 --robustness-trials 0")
        known = tuple(INSTRUCTIONS) if self.instructions == "fixed" else tuple(_library_categories())
        for c in self.categories:
            _choose("category", c, known)
        if len(set(self.categories)) != len(self.categories):
            raise InvalidInputError(f"a category is named twice in {list(self.categories)}")
        if not isinstance(self.antipodal, bool):
            raise InvalidInputError(f"antipodal={self.antipodal!r} must be true or false")
        for name, lo in (("trials_per_category", 1), ("steps_trials", 0), ("robustness_trials", 0)):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or not lo <= value <= 100_000:
                raise InvalidInputError(f"{name}={value!r} must be a whole number in {lo}..100000",
                                        hint="Table II needs at least one trial per category" if lo else None)
        check_seed(self.seed)
        check_seed(self.seed + max(self.trials_per_category, self.steps_trials, self.robustness_trials),
                   "--seed (plus the trial count)")
        if not isinstance(self.pipeline, PipelineParams):
            raise InvalidInputError(f"pipeline={self.pipeline!r} is not a PipelineParams")
        for r in self.visible_ratios:
            if not 0.05 <= r <= 1.0:
                raise InvalidInputError(f"visible ratio {r} must lie in [0.05, 1]")
        for level in self.noise_levels:
            self.pipeline_params(depth_noise_scale=level)      # validates the level

    @property
    def chosen_categories(self) -> tuple[str, ...]:
        """The categories the seen / unseen trials (and Table IV, Fig. 2) ask about: the given ones
        (of those suites, when the bank asks), else every one of the suites."""
        if self.instructions == "fixed":
            return self.categories or tuple(INSTRUCTIONS)
        pool = self.categories or tuple(_library_categories())
        return tuple(c for c in pool if category_suite(c) in self.suites)

    @property
    def clutter_categories(self) -> tuple[str, ...]:
        """The asked categories of clutter scenes: the given ones, else the seen ones."""
        if "clutter" not in self.suites or self.instructions == "fixed":     # v1 asked the categories alone
            return ()
        return self.categories or tuple(c for c in _library_categories() if category_suite(c) == "seen")

    def pipeline_params(self, **changes) -> PipelineParams:
        return replace(self.pipeline, **changes)

    def to_dict(self) -> dict:
        return configs.to_dict(self)

    @classmethod
    def from_dict(cls, data: dict, version: int | None = None) -> "BenchConfig":
        """``data`` as stored at schema ``version`` (None: today's; run.json's ``config_version``)."""
        return configs.from_dict(cls, data, "benchmark settings", version=version)

    def flat(self) -> dict:
        """to_dict with the pipeline's fields as ``pipeline.<name>`` (for messages that say what differs)."""
        d = self.to_dict()
        return d | {f"pipeline.{k}": v for k, v in d.pop("pipeline").items()}

    def run_settings(self) -> dict:
        """The settings a resumed run must share with the first (counts may grow), flat."""
        d = self.flat()
        for k in ("categories", "suites", "trials_per_category", "antipodal", "steps_trials", "robustness_trials"):
            d.pop(k)
        return d


@dataclass(frozen=True)
class Trial:
    id: str
    kind: str                    # main | antipodal | steps | visible | density | noise
    category: str
    object: str                  # the asked object (clutter: the scene's first; with a relation the judge finds
                                 # which of the namesakes it names)
    instruction: str
    part: str | None             # the part the judge measures against (None: the whole object)
    seed: int
    params: dict                 # PipelineParams as a dict (JSON, for worker processes and Ray)
    level: dict = field(default_factory=dict)     # e.g. {"steps": 5, "sampler": "ddim"} or {"visible_ratio": 0.6}
    suite: str = ""              # seen | unseen | real | clutter ("": a record made before suites were kept)
    scene: tuple[str, ...] = ()  # clutter: every object on the table, the asked one first
    meant: dict | None = None    # clutter: {"category", "relation"}: what the judge finds by the ground truth
    mesh: dict | None = None     # real, a --mesh-dir object: Source.mesh's arguments {"path", "parts", "scale"}

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "Trial":
        return cls(**(data | {"scene": tuple(data.get("scene") or ())}))


def _library_categories() -> dict[str, tuple[str, ...]]:
    from ovgrasp_studio.objects.library import categories

    return categories()


def category_suite(category: str) -> str:
    """"unseen" for a held-out (zero-shot) category, else "seen"."""
    from ovgrasp_studio.objects.splits import is_heldout

    return "unseen" if is_heldout(category) else "seen"


def category_asks(category: str) -> list[str | None]:
    """What the bank asks of a category: each labelled part, then the whole object (None)."""
    return [*_library_categories()[category], None]


def instances(suite: str, category: str) -> list[str]:
    from ovgrasp_studio.objects.library import list_objects

    names = sorted(i.name for i in list_objects(category=category, split=SUITES[_choose("suite", suite, SUITES)]))
    if not names:
        raise InvalidInputError(f"suite {suite!r} has no {category} objects")
    return names


def build_trials(config: BenchConfig) -> list[Trial]:
    """Every trial of the configuration, in a fixed order (main: seen / unseen, real, clutter;
    antipodal; Table IV; Fig. 2)."""
    from ovgrasp_studio.bench.scenes import RELATION_WORDS, clutter_scene, real_objects

    cats = list(config.chosen_categories)
    pools: dict[str, list[str]] = {}

    def pool(category):
        if category not in pools:
            pools[category] = instances(config.suite, category)
        return pools[category]

    phrasing = "test" if config.suite == "test" else "dev"
    trials: list[Trial] = []

    def bank(category, part, seed, relation=None) -> str:
        from ovgrasp_studio.bench.instructions import draw

        return draw(category, part, seed, phrasing, relation_word=RELATION_WORDS.get(relation)).text

    def ask(category, j) -> tuple[str, str | None, str]:
        """(object, part, instruction) of the category's j-th trial."""
        objects = pool(category)
        if config.instructions == "fixed":
            part, instruction = INSTRUCTIONS[category]
            return objects[j % len(objects)], part, instruction
        asks = category_asks(category)
        part = asks[(j + j // len(objects)) % len(asks)]
        return objects[j % len(objects)], part, bank(category, part, config.seed + j)

    def params_of(j, pipeline):
        return pipeline.to_dict() | {"seed": config.seed + j}

    def make(tid, kind, category, j, params, level=None):
        obj, part, instruction = ask(category, j)
        trials.append(Trial(id=tid, kind=kind, category=category, object=obj, instruction=instruction,
                            part=part, seed=config.seed + j, params=params_of(j, params), level=level or {},
                            suite=category_suite(category)))

    for c in cats:
        for i in range(config.trials_per_category):
            make(f"main-{c}-{i:04d}", "main", c, i, config.pipeline_params())
    if "real" in config.suites and config.instructions == "bank":
        for obj in real_objects(config):
            asks = [*obj.parts, None]
            for i in range(config.trials_per_category):
                part = asks[i % len(asks)]
                trials.append(Trial(id=f"main-real-{obj.slug}-{i:04d}", kind="main", category=obj.category,
                                    object=obj.name, instruction=bank(obj.category, part, config.seed + i),
                                    part=part, seed=config.seed + i, params=params_of(i, config.pipeline_params()),
                                    suite="real", mesh=obj.mesh))
    for c in config.clutter_categories:
        for i in range(config.trials_per_category):
            scene, relation = clutter_scene(config, c, i, pool)
            asks = category_asks(c)
            part = asks[(i + i // len(pool(c))) % len(asks)]
            trials.append(Trial(id=f"main-clutter-{c}-{i:04d}", kind="main", category=c, object=scene[0],
                                instruction=bank(c, part, config.seed + i, relation), part=part,
                                seed=config.seed + i, params=params_of(i, config.pipeline_params()),
                                suite="clutter", scene=scene, meant={"category": c, "relation": relation}))
    if config.antipodal:
        antipodal = config.pipeline_params(generator="antipodal")
        trials += [replace(t, id=t.id.replace("main-", "antipodal-", 1), kind="antipodal",
                           params=params_of(t.seed - config.seed, antipodal), level={"generator": "antipodal"})
                   for t in trials if t.kind == "main"]

    def cycled(j):                       # the j-th paired trial: category, index within it
        return cats[j % len(cats)], j // len(cats)

    for sampler in SAMPLERS:
        for t in config.steps_grid:
            for j in range(config.steps_trials):
                c, i = cycled(j)
                make(f"steps-{sampler}-T{t:03d}-{j:04d}", "steps", c, i,
                     config.pipeline_params(steps=t, sampler=sampler), {"steps": t, "sampler": sampler})
    for r in config.visible_ratios:
        for j in range(config.robustness_trials):
            c, i = cycled(j)
            make(f"visible-{round(r * 100):03d}-{j:04d}", "visible", c, i, config.pipeline_params(),
                 {"visible_ratio": r})
    for n in config.densities:
        for j in range(config.robustness_trials):
            c, i = cycled(j)
            make(f"density-{n:04d}-{j:04d}", "density", c, i, config.pipeline_params(n_points=n), {"n_points": n})
    for level in config.noise_levels:
        for j in range(config.robustness_trials):
            c, i = cycled(j)
            make(f"noise-{round(level * 100):04d}-{j:04d}", "noise", c, i,
                 config.pipeline_params(depth_noise_scale=level), {"depth_noise_scale": level})
    return trials
