// The app's name and version as recordings store them (package.json is the one source).
import pkg from '../../../../../package.json';

export const APP_NAME: string = pkg.name;
export const APP_VERSION: string = pkg.version;
