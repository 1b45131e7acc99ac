"""The bundled art sets (package data, installed as ``receiver.artsets``)."""
