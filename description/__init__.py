"""The ROBIN description files (urdf/, srdf/), installed as the data package robin_description."""
