"""Configuration: the schema, TOML input/output, the controllers by name, the shipped
scenarios, and the build of a run's pytrees."""

from .build import ConfiguredController as ConfiguredController
from .build import build_controller as build_controller
from .build import build_path as build_path
from .build import controllers_from_config as controllers_from_config
from .build import navigation_from_config as navigation_from_config
from .build import navigation_from_sections as navigation_from_sections
from .build import plant_errors as plant_errors
from .build import plant_from_config as plant_from_config
from .io import Config as Config
from .io import applicable_sections as applicable_sections
from .io import load_config as load_config
from .io import parse_override as parse_override
from .io import resolved_sections as resolved_sections
from .io import to_toml as to_toml
from .registry import CONTROLLERS as CONTROLLERS
from .registry import DEFAULT_CONTROLLER as DEFAULT_CONTROLLER
from .registry import ControllerSpec as ControllerSpec
from .registry import controller_names as controller_names
from .registry import controller_spec as controller_spec
from .registry import describe_controller as describe_controller
from .registry import describe_controllers as describe_controllers
from .registry import paper_params_from_sections as paper_params_from_sections
from .scenarios import list_scenarios as list_scenarios
from .scenarios import scenario_description as scenario_description
from .scenarios import scenario_file as scenario_file
from .schema import SCHEMA as SCHEMA
from .schema import describe_schema as describe_schema
