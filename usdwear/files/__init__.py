"""File IO: images read and written with their colour (``textures``: OpenImageIO, OpenColorIO),
assets opened through Ar (``assets``), atomic writes (``atomic``) and the dates a ``.tx`` is
stamped with (``tiff_dates``)."""
