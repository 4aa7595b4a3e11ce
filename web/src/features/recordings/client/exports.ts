// Every export of a recording as a named file, and the two ways to hand one out:
// download, or the Web Share API with the file where the browser can share files.
import { RECORDING_EXTENSION, RECORDING_MIME } from '../shared/recording-file';
import { writeBvh } from '../shared/bvh';
import { packetsCsv, signalsCsv } from '../shared/csv';
import { writeSmplNpz } from '../shared/npz';
import { pelvisRestOf } from '../shared/legacy-names';
import { poseFrames } from '../shared/pose-frames';
import { writeAvatarGlb } from './glb-export';
import type { Library, LoadedRecording } from './library';

export const EXPORT_FORMATS = ['uiprec', 'bvh', 'glb', 'npz', 'csv', 'packets-csv'] as const;
export type ExportFormat = (typeof EXPORT_FORMATS)[number];

/** A safe file name stem from a session name. */
export function fileStem(name: string): string {
  return name.replace(/[^\w.-]+/g, '_').replace(/^_+|_+$/g, '').slice(0, 80) || 'recording';
}

export async function exportRecording(rec: LoadedRecording, format: ExportFormat, library: Library, avatarUrl: string): Promise<File> {
  const stem = fileStem(rec.manifest.name);
  const layout = rec.manifest.frames.layout;
  const poses = () => poseFrames(layout, rec.frames, pelvisRestOf(rec.manifest));
  const file = (parts: BlobPart, ext: string, type: string) => new File([parts], `${stem}${ext}`, { type });
  switch (format) {
    case 'uiprec':
      return file((await library.file(rec)) as BlobPart, RECORDING_EXTENSION, RECORDING_MIME);
    case 'bvh':
      return file(writeBvh(poses(), rec.manifest.body_height_m), '.bvh', 'text/plain');
    case 'glb':
      return file((await writeAvatarGlb(poses(), avatarUrl, stem)) as BlobPart, '.glb', 'model/gltf-binary');
    case 'npz':
      return file(writeSmplNpz(poses()) as BlobPart, '.npz', 'application/zip');
    case 'csv':
      return file(signalsCsv(layout, rec.frames), '.signals.csv', 'text/csv');
    case 'packets-csv':
      return file(packetsCsv(rec.raw), '.packets.csv', 'text/csv');
  }
}

export function download(file: File): void {
  const url = URL.createObjectURL(file);
  const a = document.createElement('a');
  a.href = url;
  a.download = file.name;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10_000);
}

/** Shares the file where the Web Share API takes files; else downloads it. Resolves to
 * what happened. */
export async function share(file: File): Promise<'shared' | 'downloaded' | 'cancelled'> {
  if (navigator.canShare?.({ files: [file] })) {
    try {
      await navigator.share({ files: [file], title: file.name });
      return 'shared';
    } catch (e) {
      if (e instanceof DOMException && e.name === 'AbortError') return 'cancelled';
      // NotAllowedError (no user activation left) and the like: fall back to a download.
    }
  }
  download(file);
  return 'downloaded';
}
