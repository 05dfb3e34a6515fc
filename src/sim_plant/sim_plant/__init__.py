"""sim_plant package."""
