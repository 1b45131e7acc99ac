"""The bundled art sets (package data, installed as ``inkface.artsets``)."""
