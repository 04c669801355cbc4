"""The campaign stage: many scenarios of checks described in one TOML file, run and stored.

One module per concern, each importing only those before it: :mod:`.definition` (what a campaign
and a scenario are), :mod:`.schema` (checking a file's tables), :mod:`.expansion` (loading a file
into scenarios), :mod:`.outcome`, :mod:`.cosim_checks` and :mod:`.execution` (running one
scenario), :mod:`.storage` (its files, and resumption), :mod:`.local_pool` and :mod:`.dask_pool`
(running many), :mod:`.aggregation` (results.json) and :mod:`.runner` (all of it). The checks
themselves (validation.fmu_checks, tubes, metrics, audit) live beside the stage, not in it.
"""
from validation.campaign.definition import (CHECKS, DEFAULT_SETTLING_TOLERANCE, DEFAULT_STEP_SIZE,
                                            DEFAULT_STOP_TIME, DEFAULT_TIME_LIMIT, TRAJECTORY_FORMATS,
                                            TRUTH_CHECKS, Campaign, CampaignError, CampaignScenario)
from validation.campaign.expansion import load_campaign
from validation.conventions import CONFIGURATIONS, DEFAULT_DOCUMENT

# What a caller of the stage reads: loading a file and its definitions (running is in .runner).
__all__ = ["CHECKS", "CONFIGURATIONS", "DEFAULT_DOCUMENT", "DEFAULT_SETTLING_TOLERANCE", "DEFAULT_STEP_SIZE",
           "DEFAULT_STOP_TIME", "DEFAULT_TIME_LIMIT", "TRAJECTORY_FORMATS", "TRUTH_CHECKS", "Campaign",
           "CampaignError", "CampaignScenario", "load_campaign"]
