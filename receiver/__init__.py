"""inkface receiver: art sets, expression mapping, morphing, GL rendering, sinks, daemon."""
