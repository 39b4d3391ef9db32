"""Files in and out: atomic writes (:mod:`.atomic`: whole or not at all), output-folder markers
(:mod:`.marker`), input-file checks (:mod:`.inputfile`), two-column CSV tables
(:mod:`.tablefile`) and saved cases (:mod:`.caseio`)."""
