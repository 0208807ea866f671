"""The ``fusionkit`` command (:func:`fusionkit.cli.main.main`)."""
