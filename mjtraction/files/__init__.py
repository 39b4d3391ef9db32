"""Files in and out: atomic writes (:mod:`.atomic`: whole or not at all), output-folder markers
(:mod:`.marker`), input-file checks (:mod:`.inputfile`) and saved cases (:mod:`.caseio`)."""
