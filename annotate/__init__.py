"""The annotation web app: campaigns, annotator and admin pages, majority vote and export."""
