"""Configuration: the schema, TOML input/output, and the build of a run's pytrees."""

from .build import build_path as build_path
from .build import controller_from_config as controller_from_config
from .build import controllers_from_config as controllers_from_config
from .build import plant_errors as plant_errors
from .build import plant_from_config as plant_from_config
from .io import Config as Config
from .io import applicable_sections as applicable_sections
from .io import load_config as load_config
from .io import parse_override as parse_override
from .io import to_toml as to_toml
from .schema import SCHEMA as SCHEMA
from .schema import describe_schema as describe_schema
