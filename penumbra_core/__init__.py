"""What the bake and the runtime both need, and nothing else.

``bake`` imports only this package (never ``runtime``); ``runtime`` imports it
too. It holds the records and constants on which the two sides must agree.
"""
