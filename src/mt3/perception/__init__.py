"""mt3.perception: RGB-D to object clouds (`rgbd`), segmenters (`segmentation`), geometry encoders
(`encoders`), pose estimators (`pose`; learned ones in `learned`, networks in `models/`)."""
