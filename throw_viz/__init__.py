"""The live view: the system's topics relayed to the Foxglove app over WebSocket."""
