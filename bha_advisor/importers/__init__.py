"""Import real drilling data into a bag of the advisor's inputs (``bha-advisor import``).

Surveys: WITSML 1.4.1 ``trajectory`` XML (:mod:`.witsml`) or CSV (:mod:`.surveys_csv`).
Drilling logs: CSV with a column map (:mod:`.csv_log`, :mod:`.mapping`), LAS 2.0
(:mod:`.las`) or WITSML 1.4.1 ``log`` XML. Units come from the files' declarations
(:mod:`.unit_table`); :mod:`.build` makes the time base and the samples (the MWD continuous
inclination readings checked by :mod:`.continuous`); a steering table (``--steering``) is read
by :mod:`.steering_table`; :mod:`.importer` ties it together and writes the bag atomically.

Layer rule: may import ``model``, ``well``, ``twin``, ``io``, ``params``, ``msgs`` and ``bag``;
never rclpy, never Rerun.
"""
