"""Campaigns: many flights of scenarios, controllers and parameter sets, each sample of the
vehicle, its sensors, the wind and the link drawn from stated distributions (docs/campaigns.md).

``spec`` reads and checks a campaign file (its schema, ``SCHEMA``), ``draws`` turns it into
flights, each with its own draws, ``fly`` flies one on a worker into one table row, ``table`` is
the result table (Parquet parts appended as flights end), ``report`` writes report.md from the
table alone, ``search`` the gain search (Optuna), ``cli`` pil-campaign. A study gives the
report its claims through ``report.CLAIMS`` (a plug-in point: pil_bench imports no study).
"""
