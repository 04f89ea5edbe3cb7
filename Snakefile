# lfd: reproduce both papers end to end.
#
#   snakemake                      # everything, on the embedded defaults (profile workflow/profiles/default)
#   snakemake --workflow-profile workflow/profiles/ci        # tiny sizes, seconds
#   snakemake --workflow-profile workflow/profiles/slurm     # on a SLURM cluster
#
# The parameters live in the Hydra tree conf/ only; workflow/rules/common.smk
# composes it (Hydra compose API) to find the cells of every study.

import os
import sys

from snakemake.utils import validate

# Snakemake's own config only passes Hydra overrides through: a misspelt key fails here
validate(config, "workflow/schemas/config.schema.yaml")


report: "workflow/report/workflow.rst"


# Snakemake's scheduler keeps one re-selection timer, not one per finished job (workflow/lib/lfd_scheduler_fix.py)
sys.path.insert(0, os.path.join(workflow.basedir, "workflow", "lib"))
import lfd_scheduler_fix

lfd_scheduler_fix.install_scheduler_fix()

# SIGINT, SIGTERM and SIGHUP stop the running jobs too, not only Snakemake (workflow/lib/lfd_stop.py)
import lfd_stop

lfd_stop.install(workflow)

include: "workflow/rules/common.smk"
include: "workflow/rules/tracking.smk"
include: "workflow/rules/synth.smk"
include: "workflow/rules/align.smk"
include: "workflow/rules/sculpt.smk"
include: "workflow/rules/deformable.smk"
include: "workflow/rules/report.smk"


rule all:
    default_target: True
    input:
        study_targets(),
        rules.report_md.output,


# The scheduler's own CPU (its process, not the jobs'), a line of the run log that
# workflow/scripts/profile_reproduction.py reports next to the Elapsed time.
onsuccess:
    import resource

    from snakemake.logging import logger

    _ru = resource.getrusage(resource.RUSAGE_SELF)
    logger.info(f"lfd: Snakemake's own process used {_ru.ru_utime + _ru.ru_stime:.1f} s of CPU")
