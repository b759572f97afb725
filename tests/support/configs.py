"""Config records as older versions stored them, for the migration tests."""


def schema1_bench() -> dict:
    """BenchConfig as run.json stored it before config_version 2: the pipeline's fields flat."""
    from ovgrasp_studio.bench.suite import BenchConfig

    d = BenchConfig().to_dict()
    pipeline = d.pop("pipeline")
    return d | {k: pipeline[k] for k in ("candidates", "steps", "sampler", "temperature", "n_views", "top_band_m",
                                         "waist", "record_rollouts")}
