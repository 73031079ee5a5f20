// The object-detector hook: any Core ML object-detection model the user adds (no model ships
// with Touvigation) -> `detections` messages (docs/bridge.md "detections").
//
// To use one: add a compiled model to the app target (Xcode compiles a dragged-in `.mlmodel` or
// `.mlpackage` to `<Name>.mlmodelc`), then `ObjectDetector.bundled(named: "<Name>")`. Any model
// whose Vision results are `VNRecognizedObjectObservation` works (YOLO exports with NMS, Apple's
// Create ML object detectors). Labels are used as the model gives them; the engine matches COCO
// names ("cup", "bottle", "chair") and their synonyms (engine/src/ground/vocab.rs).

import CoreML
import Vision

final class ObjectDetector {
    /// Detection every few frames is plenty: the engine fuses boxes over time and views.
    var minInterval_s: TimeInterval = 1.0 / 10.0
    /// Boxes below this score are not sent.
    var minScore: Float = 0.25
    /// Delivered on the main queue.
    var onDetections: ((DetectionsMessage) -> Void)?

    private let request: VNCoreMLRequest
    private let queue = DispatchQueue(label: "touvigation.detector", qos: .userInitiated)
    private var busy = false
    private var lastRunTimestamp_s: TimeInterval = -.infinity

    init(model: MLModel) throws {
        let visionModel = try VNCoreMLModel(for: model)
        request = VNCoreMLRequest(model: visionModel)
        // Boxes normalised to the whole image (not a centre crop), like the engine expects.
        request.imageCropAndScaleOption = .scaleFill
    }

    /// A compiled model in the app bundle, or nil when there is none (the app then runs without a
    /// detector and says so in its hello: `capabilities.detector = false`).
    static func bundled(named name: String) -> ObjectDetector? {
        guard let url = Bundle.main.url(forResource: name, withExtension: "mlmodelc") else { return nil }
        do {
            let configuration = MLModelConfiguration()
            configuration.computeUnits = .all
            return try ObjectDetector(model: MLModel(contentsOf: url, configuration: configuration))
        } catch {
            return nil
        }
    }

    /// Called on the main queue for every frame; at most one request runs at a time.
    func process(_ pixelBuffer: CVPixelBuffer, frameTimestamp_s: TimeInterval) {
        guard !busy, frameTimestamp_s - lastRunTimestamp_s >= minInterval_s else { return }
        busy = true
        lastRunTimestamp_s = frameTimestamp_s
        queue.async { [weak self] in
            guard let self else { return }
            let message = self.detect(pixelBuffer, frameTimestamp_s: frameTimestamp_s)
            DispatchQueue.main.async {
                self.busy = false
                if let message { self.onDetections?(message) }
            }
        }
    }

    private func detect(_ pixelBuffer: CVPixelBuffer, frameTimestamp_s: TimeInterval) -> DetectionsMessage? {
        // `.up`: boxes in the captured image's sensor orientation, the frame of the intrinsics.
        let handler = VNImageRequestHandler(cvPixelBuffer: pixelBuffer, orientation: .up, options: [:])
        do {
            try handler.perform([request])
        } catch {
            return nil
        }
        let observations = (request.results as? [VNRecognizedObjectObservation]) ?? []
        let items: [DetectionItem] = observations.compactMap { o in
            guard let best = o.labels.first, best.confidence >= minScore else { return nil }
            let b = o.boundingBox // normalised, origin bottom-left
            return DetectionItem(
                label: best.identifier,
                score: best.confidence,
                boxNorm: [Float(b.minX), Float(1 - b.maxY), Float(b.maxX), Float(1 - b.minY)]
            )
        }
        // An empty set is information too: nothing detectable in this frame.
        return DetectionsMessage(hostTimeS: hostNowS(), frameTimestampS: frameTimestamp_s, items: Array(items.prefix(256)))
    }
}
