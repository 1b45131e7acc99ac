"""Authoring tools: art sets from a video, previews of an art set's drawings."""
