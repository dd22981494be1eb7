"""usdwear: usage-based wear for OpenUSD pipelines.

Importing this package registers the codeless ``WearAPI`` and ``WearStoryAPI`` schemas with
USD. Import it before any stage is opened (or set ``PXR_PLUGINPATH_NAME`` to the folder
``usdwear plugin-path`` prints).
"""

from __future__ import annotations

from usdwear import schema as _schema

__version__ = "0.1.0"

_schema.register()
