"""The WGS84 ellipsoid, which Cesium's terrain and EPSG:4326 longitudes and latitudes are on.

One home for its constants: the terrain layers' heights and normals (`codec.tiles.surface`)
and quantized-mesh's header (`codec.export.terrain`) read them here. It imports nothing, so
neither side reaches the other through it (a submodule of `codec.tiles` would run the tile
sets' package, and with it the encoder, for the exporter).
"""
A = 6378137.0  # semi-major axis, metres
B = 6356752.314245179  # semi-minor axis
E2 = 1.0 - (B / A) ** 2  # first eccentricity, squared
