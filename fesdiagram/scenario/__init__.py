"""A scenario file -> a validated, resolved Scenario, and the typed plan of blocks.

The modules: ``schema.py`` (the dataclasses and allowed values), ``typed_yaml.py`` (the
structural pass and Drake's typed load, located errors), ``participants.py``, ``seeds.py``,
``marker_specs.py`` (the ``--markers`` parser), ``loading.py`` (load, validate, dump),
``run_setup.py`` (what a run sets beside its scenario) and ``plan.py`` (scenario + participant
-> every block's settings). The names below are the layer's API::

    from fesdiagram.scenario import load_scenario, load_scenario_text, dump_scenario
"""

from fesdiagram.scenario.loading import dump_scenario, load_scenario, load_scenario_text
from fesdiagram.scenario.run_setup import RunSetup
from fesdiagram.scenario.schema import Scenario

__all__ = ["RunSetup", "Scenario", "dump_scenario", "load_scenario", "load_scenario_text"]
