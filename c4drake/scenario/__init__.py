"""Scenarios: the schema (`schema`), loading a scenario file (`loading`), the checks that
relate its sections (`checks`) and its resolution into what the loop is built from
(`resolve`). The names below are the ones `c4drake.scenario` has always offered."""

from c4drake.scenario.checks import MAX_LOG_SAMPLES
from c4drake.scenario.loading import TensionLimitWarning, apply_robot, load_scenario
from c4drake.scenario.schema import (CONTROLLER_KINDS, MAX_DURATION, AllocatorConfig,
                                     CableConfig, CascadeConfig, CompositeConfig,
                                     ControllerConfig, ControllerModelConfig, Geometry,
                                     PlantConfig, Scenario, ScheduleConfig, TensionLimit,
                                     Trajectory)
from c4drake.scenario.sensing import (ESTIMATOR_SOURCES, EncoderConfig, EstimatorConfig,
                                      FaultConfig, LoadCellConfig, PoseSensorConfig,
                                      SensorsConfig)

__all__ = ["CONTROLLER_KINDS", "ESTIMATOR_SOURCES", "MAX_DURATION", "MAX_LOG_SAMPLES",
           "AllocatorConfig", "CableConfig", "CascadeConfig", "CompositeConfig",
           "ControllerConfig", "ControllerModelConfig", "EncoderConfig", "EstimatorConfig",
           "FaultConfig", "Geometry", "LoadCellConfig", "PlantConfig", "PoseSensorConfig",
           "Scenario", "ScheduleConfig", "SensorsConfig", "TensionLimit", "TensionLimitWarning",
           "Trajectory", "apply_robot", "load_scenario"]
