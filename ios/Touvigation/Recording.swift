// `save_recording` chunks (docs/bridge.md) -> one file in Documents, then the share sheet.
// The page sends the MCAP bytes in order, base64, at most 256 KiB a chunk; index 0 starts the file.

import Foundation

enum RecordingError: Error {
    case badName
    case outOfOrder(expected: Int, got: Int)
    case badChunk
    case tooLarge
    case sizeMismatch(expected: Int, written: Int)
    case io(Error)

    /// A sentence for the page and the screen reader.
    var message: String {
        switch self {
        case .badName: return "The recording could not be saved because its name is not a valid file name."
        case .outOfOrder: return "The recording could not be saved because its parts arrived out of order."
        case .badChunk: return "The recording could not be saved because a part of it was damaged."
        case .tooLarge: return "The recording is too large to save."
        case .sizeMismatch: return "The recording could not be saved because it arrived incomplete."
        case .io: return "The recording could not be written to the phone's storage."
        }
    }
}

final class RecordingWriter {
    /// A session of an hour with depth at 10 Hz is well below this.
    static let maxBytes = 2 << 30

    private struct Open {
        let name: String
        let url: URL
        let handle: FileHandle
        var nextIndex: Int
        var written: Int
    }

    private var open: Open?

    private static let validName = try! NSRegularExpression(pattern: "^[A-Za-z0-9][A-Za-z0-9._-]{0,99}$")

    static func isValidName(_ name: String) -> Bool {
        validName.firstMatch(in: name, range: NSRange(name.startIndex..., in: name)) != nil
    }

    /// Appends one chunk; returns the file's URL after the last one.
    func receive(_ chunk: SaveRecordingChunk) throws -> URL? {
        guard RecordingWriter.isValidName(chunk.name) else { throw RecordingError.badName }
        guard chunk.totalBytes >= 0, chunk.totalBytes <= RecordingWriter.maxBytes else { throw RecordingError.tooLarge }
        if chunk.index == 0 {
            try start(name: chunk.name)
        }
        guard var current = open, current.name == chunk.name, current.nextIndex == chunk.index else {
            abandon()
            throw RecordingError.outOfOrder(expected: open?.nextIndex ?? 0, got: chunk.index)
        }
        guard let bytes = Data(base64Encoded: chunk.base64) else {
            abandon()
            throw RecordingError.badChunk
        }
        guard current.written + bytes.count <= chunk.totalBytes else {
            abandon()
            throw RecordingError.sizeMismatch(expected: chunk.totalBytes, written: current.written + bytes.count)
        }
        do {
            try current.handle.write(contentsOf: bytes)
        } catch {
            abandon()
            throw RecordingError.io(error)
        }
        current.written += bytes.count
        current.nextIndex += 1
        open = current
        guard chunk.last else { return nil }
        open = nil
        try? current.handle.close()
        guard current.written == chunk.totalBytes else {
            try? FileManager.default.removeItem(at: current.url)
            throw RecordingError.sizeMismatch(expected: chunk.totalBytes, written: current.written)
        }
        return current.url
    }

    private func start(name: String) throws {
        abandon()
        do {
            let documents = try FileManager.default.url(for: .documentDirectory, in: .userDomainMask, appropriateFor: nil, create: true)
            let url = documents.appendingPathComponent(name, isDirectory: false)
            // Truncates an earlier file of the same name: the page names recordings by time.
            guard FileManager.default.createFile(atPath: url.path, contents: nil) else {
                throw RecordingError.io(CocoaError(.fileWriteUnknown))
            }
            let handle = try FileHandle(forWritingTo: url)
            open = Open(name: name, url: url, handle: handle, nextIndex: 0, written: 0)
        } catch let error as RecordingError {
            throw error
        } catch {
            throw RecordingError.io(error)
        }
    }

    /// Drops a half-written file: a partial MCAP would only confuse later.
    func abandon() {
        guard let current = open else { return }
        open = nil
        try? current.handle.close()
        try? FileManager.default.removeItem(at: current.url)
    }
}
