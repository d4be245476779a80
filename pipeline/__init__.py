"""The demo pipeline (``cocotasks demo``): drives every room, world to report; nothing imports it back."""
