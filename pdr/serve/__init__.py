"""The live server: phones push their sensors, the walk appears live on its floor plan (``pdr serve``)."""
