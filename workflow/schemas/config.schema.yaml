# JSON schema of Snakemake's own `config` (snakemake --config key=value, or `config:` in a
# profile); checked by the Snakefile with snakemake.utils.validate before anything is composed.
# Every parameter of the studies lives in the Hydra tree conf/, not here: Snakemake's config only
# passes Hydra overrides through, e.g.
#   snakemake --config 'overrides=["budget=ci","study.seeds=[3,4]"]'
$schema: "https://json-schema.org/draft/2020-12/schema"
description: >-
  Snakemake config of the lfd workflow: `overrides`, a list of Hydra overrides (strings such as
  "budget=ci") added to every composed config and every stage's command, and `share_cells`;
  parameters themselves are set in conf/ or through those overrides.
type: object
properties:
  overrides:
    description: Hydra overrides for every stage, e.g. ["budget=ci", "study.seeds=[3,4]"].
    type: array
    items:
      type: string
      pattern: "^(~\\S+|[^=\\s][^=]*=.*)$"
      description: One Hydra override `key=value` (or `group=option`, `+key=value`, `~key`).
    default: []
  share_cells:
    description: >-
      Compute a cell that several studies share once (the default); 0 or false computes it in
      every study, to compare runs with and without sharing (workflow/scripts/compare_runs.py).
    type: [boolean, integer, string]
    default: true
additionalProperties: false
