flyvo_add_subfolders()
