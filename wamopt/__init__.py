"""wamopt — multiresolution Laplacian trajectory replanning for robot arms."""

from wamopt.errors import WamoptError

__all__ = ["WamoptError"]
__version__ = "0.1.0"
