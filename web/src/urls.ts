// Where the server serves the files the UI reads besides the API (server/manylights_server/webfiles.py).
export const SCENES_URL = "files/scenes";
