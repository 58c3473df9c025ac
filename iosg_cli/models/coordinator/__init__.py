"""Push-grasp coordinator classifiers: IOSG's f_a and GTI's five-feature MLP."""

from iosg_cli.models.coordinator.configuration_coordinator import CoordinatorConfig  # noqa: F401
from iosg_cli.models.coordinator.features import (  # noqa: F401
    coordinator_features, estimated_target_mask, features_from_maps, grasp_crop,
)
from iosg_cli.models.coordinator.modeling_coordinator import (  # noqa: F401
    CoordinatorModel, load_coordinator, save_coordinator,
)
